# Fuzz targets (issue 9): the scene loader and the bed-file reader under libFuzzer + AddressSanitizer +
# UndefinedBehaviorSanitizer. Configure with `cmake --preset fuzz` (clang; the whole solver library is compiled
# with the sanitizers and coverage), then `ctest --preset fuzz` runs each target on 1e5 inputs from the seed corpus
# (the project's scenes and beds).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CAISSON_FUZZ needs clang with libFuzzer (cmake --preset fuzz; Debian: clang, libomp-dev)")
endif()
foreach(t fuzz_scene fuzz_bed)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE caisson_solver)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
set(runs ${CAISSON_FUZZ_RUNS})
add_test(NAME fuzz_scene COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.sh $<TARGET_FILE:fuzz_scene>
         ${PROJECT_SOURCE_DIR} scene ${runs})
add_test(NAME fuzz_bed COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.sh $<TARGET_FILE:fuzz_bed>
         ${PROJECT_SOURCE_DIR} bed ${runs})
set_tests_properties(fuzz_scene fuzz_bed PROPERTIES LABELS fuzz TIMEOUT 3600)
