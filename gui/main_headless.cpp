// caisson-gui-headless: the interface rendered off-screen into an OSMesa buffer (no window, no X display),
// for scripted runs, image generation and the tests. Links OSMesa only (never libGL/GLX).
#include <GL/osmesa.h>
#include <GL/gl.h>
#include <cstdio>
#include <vector>
#include <fmt/format.h>
#include <imgui.h>
#include <backends/imgui_impl_opengl3.h>
#include "core/error.hpp"
#include "gui/frontend.hpp"

using namespace caisson;

namespace {
class OsmesaPlatform : public gui::Platform {
 public:
  OsmesaPlatform(int w, int h) : w_(w), h_(h), buf_(size_t(w) * h * 4) {
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0, OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    ctx_ = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!ctx_) throw CapabilityError("OSMesa: cannot create an OpenGL 3.3 core context");
    if (!OSMesaMakeCurrent(ctx_, buf_.data(), GL_UNSIGNED_BYTE, w, h))
      throw CapabilityError("OSMesa: cannot make the context current");
  }
  ~OsmesaPlatform() override { OSMesaDestroyContext(ctx_); }
  void new_frame() override {
    ImGuiIO& io = ImGui::GetIO();
    io.DisplaySize = ImVec2(float(w_), float(h_));
    io.DeltaTime = 1.0f / 60.0f;
  }
  void present() override { glFinish(); }
  bool should_close() override { return false; }
  bool interactive() const override { return false; }
  void framebuffer_size(int& w, int& h) override { w = w_, h = h_; }

 private:
  int w_, h_;
  std::vector<unsigned char> buf_;
  OSMesaContext ctx_ = nullptr;
};
}  // namespace

int main(int argc, char** argv) {
  gui::Options opt;
  if (int rc = gui::parse_options(argc, argv, opt); rc >= 0) return rc;
  opt.headless = true;
  try {
    OsmesaPlatform platform(opt.width, opt.height);
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;
    gui::apply_style();
    if (!ImGui_ImplOpenGL3_Init("#version 330")) throw CapabilityError("ImGui: the OpenGL 3 renderer did not start");
    fmt::print("caisson-gui-headless: {} ({}), {}x{}\n", (const char*)glGetString(GL_VERSION),
               (const char*)glGetString(GL_RENDERER), opt.width, opt.height);
    int rc = 0;
    {
      gui::Session session(opt);
      rc = gui::run_frontend(session, platform);
    }
    ImGui_ImplOpenGL3_Shutdown();
    ImGui::DestroyContext();
    return rc;
  } catch (const CaissonError& e) {
    fmt::print(stderr, "caisson-gui: {}\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    fmt::print(stderr, "caisson-gui: error: {}\n", e.what());
    return 1;
  }
}
