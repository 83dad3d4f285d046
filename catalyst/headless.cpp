// Headless rendering: Debian's ParaView renders through GLX, so it needs an X display. Without one the
// program starts itself again under `xvfb-run -a` (a private virtual X server for the run's lifetime).
#include <unistd.h>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>
#include <fmt/format.h>
#include "catalyst/adaptor.hpp"

namespace caisson::catalyst {

namespace {
std::string find_in_path(const char* exe) {
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "/usr/bin:/bin";
  size_t start = 0;
  while (start <= p.size()) {
    size_t end = p.find(':', start);
    if (end == std::string::npos) end = p.size();
    std::filesystem::path cand = std::filesystem::path(p.substr(start, end - start)) / exe;
    if (access(cand.c_str(), X_OK) == 0) return cand.string();
    start = end + 1;
  }
  return {};
}
}  // namespace

void ensure_display(int argc, char** argv) {
  const char* d = std::getenv("DISPLAY");
  if (d && *d) return;
  if (std::getenv("CAISSON_UNDER_XVFB"))
    throw CapabilityError("--catalyst: xvfb-run started but gave no DISPLAY; rendering is impossible here");
  const std::string xvfb = find_in_path("xvfb-run");
  if (xvfb.empty())
    throw CapabilityError(
        "--catalyst: rendering needs an X display: DISPLAY is not set and xvfb-run is not installed "
        "(install the Debian packages xvfb and xauth, or run on a machine with a display)");
  std::error_code ec;
  const std::string self = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  // -a picks the first free display from -n on; starting from a number of our own keeps runs that start
  // together (ctest -j, several users) from racing for the same one.
  const std::string first = std::to_string(100 + getpid() % 20000);
  // kXvfbServerArgs (adaptor.hpp): -ac, any client without xauth's cookie; -noreset, no reset between clients.
  std::vector<std::string> args = {xvfb, "-a", "-n", first, "-s", kXvfbServerArgs, ec ? argv[0] : self};
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  std::vector<char*> cargs;
  for (auto& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  setenv("CAISSON_UNDER_XVFB", "1", 1);
  fmt::print(stderr, "caisson: no DISPLAY; rendering under {} -a -s \"{}\" (a virtual X server)\n", xvfb,
             kXvfbServerArgs);
  std::fflush(stderr);
  execv(xvfb.c_str(), cargs.data());
  throw CapabilityError(fmt::format("--catalyst: cannot start {}: {}", xvfb, std::strerror(errno)));
}

}  // namespace caisson::catalyst
