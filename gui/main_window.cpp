// caisson-gui: the interface in a GLFW window (OpenGL 3.3 core through libGL/GLX). `--headless` hands over to
// caisson-gui-headless (next to this executable), so that no process links both GL stacks.
#include <unistd.h>
#include <climits>
#include <cstring>
#include <string>
#include <vector>
#include <GLFW/glfw3.h>
#include <fmt/format.h>
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include "core/error.hpp"
#include "gui/frontend.hpp"

using namespace caisson;

namespace {
class GlfwPlatform : public gui::Platform {
 public:
  GlfwPlatform(int w, int h) {
    if (!glfwInit()) throw CapabilityError("GLFW: cannot initialise (no display? use --headless)");
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    win_ = glfwCreateWindow(w, h, "caisson-gui", nullptr, nullptr);
    if (!win_) throw CapabilityError("GLFW: cannot open an OpenGL 3.3 core window (use --headless)");
    glfwMakeContextCurrent(win_);
    glfwSwapInterval(1);  // vsync: the interface never renders faster than the display
  }
  ~GlfwPlatform() override {
    glfwDestroyWindow(win_);
    glfwTerminate();
  }
  void new_frame() override {
    glfwPollEvents();
    ImGui_ImplGlfw_NewFrame();
  }
  void present() override { glfwSwapBuffers(win_); }
  bool should_close() override { return glfwWindowShouldClose(win_); }
  bool interactive() const override { return true; }
  void framebuffer_size(int& w, int& h) override { glfwGetFramebufferSize(win_, &w, &h); }
  GLFWwindow* window() { return win_; }

 private:
  GLFWwindow* win_ = nullptr;
};

// The headless executable sits next to this one.
int exec_headless(int argc, char** argv) {
  char self[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) throw CapabilityError("--headless: cannot find this executable");
  self[n] = 0;
  std::string path(self);
  path = path.substr(0, path.rfind('/') + 1) + "caisson-gui-headless";
  std::vector<char*> args(argv, argv + argc);
  args[0] = const_cast<char*>(path.c_str());
  args.push_back(nullptr);
  execv(path.c_str(), args.data());
  throw CapabilityError(fmt::format("--headless: cannot run {}: {}", path, std::strerror(errno)));
}
}  // namespace

int main(int argc, char** argv) {
  try {
    for (int i = 1; i < argc; ++i)
      if (std::strcmp(argv[i], "--headless") == 0) return exec_headless(argc, argv);
    gui::Options opt;
    if (int rc = gui::parse_options(argc, argv, opt); rc >= 0) return rc;
    GlfwPlatform platform(opt.width, opt.height);
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;
    gui::apply_style();
    ImGui_ImplGlfw_InitForOpenGL(platform.window(), true);
    if (!ImGui_ImplOpenGL3_Init("#version 330")) throw CapabilityError("ImGui: the OpenGL 3 renderer did not start");
    int rc = 0;
    {
      gui::Session session(opt);
      rc = gui::run_frontend(session, platform);
    }
    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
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
