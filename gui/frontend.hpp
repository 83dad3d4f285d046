#pragma once
// The interface of caisson-gui: ImGui panels drawn from the newest snapshot, on the interface thread only.
// The two executables differ only in their Platform (a GLFW window, or an OSMesa buffer).
#include <string>
#include <vector>
#include "gui/layout.hpp"
#include "gui/session.hpp"

namespace caisson::gui {

class Platform {  // one GL context, current on the calling (interface) thread
 public:
  virtual ~Platform() = default;
  virtual void new_frame() = 0;                    // platform part of ImGui's frame (input, display size)
  virtual void present() = 0;                      // swap or finish
  virtual bool should_close() = 0;
  virtual bool interactive() const = 0;            // a window a person uses
  virtual void framebuffer_size(int& w, int& h) = 0;
};

// ImGui's dark style with the window background set to kBackground (what the pixel tests call empty).
void apply_style();

// Reads the current framebuffer (after rendering, before presenting) and writes a PNG; rows top first.
bool write_screenshot(const std::string& path, int w, int h);

// Runs the interface until the window closes (or, headless, until the run is done): returns the exit code.
// The ImGui context and the renderer backend (ImGui_ImplOpenGL3) are set up by the caller.
int run_frontend(Session& session, Platform& platform);

}  // namespace caisson::gui
