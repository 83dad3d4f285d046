find_package(GTest QUIET)
if(NOT GTest_FOUND)
  # GPU machine: build GoogleTest from the sources of Debian's googletest package carried in CAISSON_DEPS_DIR.
  if(NOT EXISTS ${CAISSON_DEPS_DIR}/googletest/CMakeLists.txt)
    message(FATAL_ERROR "GoogleTest not found: install libgtest-dev, or set CAISSON_DEPS_DIR (see .ci/gpu-bundle)")
  endif()
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  add_subdirectory(${CAISSON_DEPS_DIR}/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  add_library(GTest::gtest ALIAS gtest)
  add_library(GTest::gtest_main ALIAS gtest_main)
endif()
include(GoogleTest)

# Each test binary gets ctest labels: unit | validation | gpu | long | bench.
function(caisson_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE caisson_solver GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()

caisson_test(test_lattice unit test_lattice.cpp)
caisson_test(test_scene unit test_scene.cpp)
caisson_test(test_fluid validation test_fluid.cpp)
caisson_test(test_fluid_long long test_fluid_long.cpp)
caisson_test(test_grains validation test_grains.cpp)
caisson_test(test_coupling validation test_coupling.cpp)
caisson_test(test_grains_long long test_grains_long.cpp)
caisson_test(test_piping unit test_piping.cpp)
caisson_test(test_darcy unit test_darcy.cpp)
caisson_test(test_bucket validation test_bucket.cpp)
# The watchdog's grain checks (overlap, leaving the domain, not finite).
caisson_test(test_watchdog unit test_watchdog.cpp)
target_compile_definitions(test_watchdog PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_bucket PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_scene PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(CAISSON_HAVE_CUDA)
  caisson_test(test_fluid_gpu gpu test_fluid_gpu.cpp)
  caisson_test(test_grains_gpu gpu test_grains_gpu.cpp)
  caisson_test(test_coupling_gpu gpu test_coupling_gpu.cpp)
  target_compile_definitions(test_coupling_gpu PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The command line, end to end: exit codes and the files a run writes.
add_test(NAME cli_bad_scenes COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_bad_scenes.sh $<TARGET_FILE:caisson>
         ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_bad_scenes PROPERTIES LABELS unit)
add_test(NAME cli_run_demo COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_run.sh $<TARGET_FILE:caisson>
         ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_run_demo PROPERTIES LABELS unit)
add_test(NAME cli_bucket COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_bucket.sh $<TARGET_FILE:caisson>
         ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_bucket PROPERTIES LABELS validation)
add_test(NAME cli_watchdog COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_watchdog.sh $<TARGET_FILE:caisson>
         ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_watchdog PROPERTIES LABELS unit)

# Steering log and replay (solver/sim/replay.hpp); the front-end's own tests when caisson-gui is built.
caisson_test(test_replay unit gui/test_replay.cpp)
target_compile_definitions(test_replay PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

find_package(HDF5 COMPONENTS C QUIET)  # the same test solver/ makes: checkpoints exist only with HDF5
if(HDF5_FOUND)
  # Checkpoint and restart (solver/io/checkpoint.hpp): bit-for-bit continuation, fault while writing, bad files.
  caisson_test(test_checkpoint unit test_checkpoint.cpp)
  target_compile_definitions(test_checkpoint PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME cli_checkpoint COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_checkpoint.sh $<TARGET_FILE:caisson>
           ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_checkpoint PROPERTIES LABELS unit)
endif()
if(CAISSON_HAVE_GUI)
  add_subdirectory(gui)
endif()

# The launcher of the tests under mpirun (here and in catalyst/), when MPI is built.
if(CAISSON_HAVE_MPI)
  # Shared-memory messages by copy: the single-copy mechanism (CMA, process_vm_readv) is refused in many
  # containers, where Open MPI 4 then fails the run instead of falling back.
  set(CAISSON_MPIRUN ${CAISSON_MPIEXEC} --oversubscribe --mca btl_vader_single_copy_mechanism none)
  execute_process(COMMAND id -u OUTPUT_VARIABLE _caisson_uid OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(_caisson_uid STREQUAL "0")
    list(APPEND CAISSON_MPIRUN --allow-run-as-root)  # Open MPI refuses root without it (containers, CI)
  endif()
endif()

# In-situ visualisation (ParaView Catalyst), when the adaptor is built.
add_subdirectory(catalyst)

# The x-slab decomposition and the exchange between blocks as threads of one process (every build, MPI or not).
caisson_test(test_decomposition unit test_decomposition.cpp)
target_compile_definitions(test_decomposition PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# MPI (solver/parallel, domain/decomposition): the distributed run against the single-process run, on 1, 2 and 4
# ranks oversubscribed on the 2-core machine; registered only when MPI is built. One OpenMP thread per rank.
if(CAISSON_HAVE_MPI)
  add_executable(test_mpi test_mpi.cpp)
  target_link_libraries(test_mpi PRIVATE caisson_solver GTest::gtest)
  target_compile_definitions(test_mpi PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  foreach(np 1 2 4)
    add_test(NAME mpi_agreement_np${np} COMMAND ${CAISSON_MPIRUN} -np ${np} $<TARGET_FILE:test_mpi>)
    set_tests_properties(mpi_agreement_np${np} PROPERTIES LABELS validation PROCESSORS 2
                         ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
  endforeach()
  # The command line under mpirun: monitors.csv of `caisson run` on 1, 2 and 4 ranks against the plain run, the
  # run directory written once, checkpoints per rank and a restart on 2 ranks continuing bit for bit.
  string(REPLACE ";" " " _caisson_mpirun_line "${CAISSON_MPIRUN}")
  add_test(NAME cli_mpi COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_mpi.sh $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR}
           "${_caisson_mpirun_line}")
  set_tests_properties(cli_mpi PROPERTIES LABELS validation PROCESSORS 2
                       ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
endif()
