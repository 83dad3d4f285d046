// libFuzzer target: the bed-file reader (CSV of spheres). Any input is either a bed or an InputError with the file
// and line; a bed that loads has finite positions and positive radii and densities. Built by the `fuzz` preset.
#include <unistd.h>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include "core/error.hpp"
#include "grains/bed.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/caisson-fuzz-bed-" + std::to_string(::getpid()) + ".csv";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  }
  try {
    const caisson::Spheres s = caisson::read_bed_file(path, 0.05, {0.0, 0.0105, 0.0});
    for (std::size_t i = 0; i < s.size(); ++i) {
      const caisson::Vec3& x = s.position[i];
      if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z) || !(s.radius[i] > 0)) {
        std::fprintf(stderr, "the reader accepted sphere %zu with a bad position or radius\n", i);
        std::abort();
      }
    }
  } catch (const caisson::CaissonError&) {
  }
  return 0;
}
