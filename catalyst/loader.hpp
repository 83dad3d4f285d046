#pragma once
// Loads the Catalyst adaptor library at run time (dlopen), so that `caisson` starts without ParaView's
// ~200 libraries (several seconds) unless a run asks for --catalyst. The library's path is fixed at
// build time (CAISSON_CATALYST_MODULE); the environment variable of that name overrides it.
#include <dlfcn.h>
#include <cstdlib>
#include <memory>
#include <string>
#include <fmt/format.h>
#include "catalyst/adaptor.hpp"

namespace caisson::catalyst {

inline std::unique_ptr<Adaptor> load_adaptor(const AdaptorOptions& options, const Simulation& sim) {
  const char* env = std::getenv("CAISSON_CATALYST_MODULE");
  const std::string path = env && *env ? env : CAISSON_CATALYST_MODULE;
  void* lib = dlopen(path.c_str(), RTLD_NOW | RTLD_GLOBAL);  // kept open for the life of the process
  if (!lib) throw CapabilityError(fmt::format("--catalyst: cannot load the Catalyst adaptor: {}", dlerror()));
  using Factory = Adaptor* (*)(const AdaptorOptions&, const Simulation&);
  auto make = reinterpret_cast<Factory>(dlsym(lib, "caisson_catalyst_new"));
  if (!make) throw CapabilityError(fmt::format("--catalyst: {} has no caisson_catalyst_new", path));
  return std::unique_ptr<Adaptor>(make(options, sim));
}

}  // namespace caisson::catalyst
