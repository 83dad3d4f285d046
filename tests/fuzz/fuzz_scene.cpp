// libFuzzer target: the scene loader. Any input is either a scene or an InputError naming the problem; a scene
// that loads prints back (scene_to_toml) to a text that loads again to the same printed scene. Anything else (a
// crash, another exception, a hang, a sanitizer report) is a bug. Built by the `fuzz` preset (clang).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include "core/error.hpp"
#include "core/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  caisson::Scene scene;
  try {
    scene = caisson::parse_scene(text, "fuzz.toml");
  } catch (const caisson::CaissonError&) {
    return 0;  // refused with a message: what bad input must get
  }
  const std::string printed = caisson::scene_to_toml(scene);
  try {
    const std::string again = caisson::scene_to_toml(caisson::parse_scene(printed, "fuzz.toml"));
    if (again != printed) {
      std::fprintf(stderr, "the printed scene does not print back the same:\n%s\n---\n%s\n", printed.c_str(),
                   again.c_str());
      std::abort();
    }
  } catch (const caisson::CaissonError& e) {
    std::fprintf(stderr, "a scene that loaded printed a scene that does not load: %s\n%s\n", e.what(), printed.c_str());
    std::abort();
  }
  return 0;
}
