cmake_minimum_required(VERSION 3.24)
project(Caisson VERSION 0.1.0 LANGUAGES C CXX)

# Caisson: grain-scale piping erosion around suction buckets (LBM-DEM, PSM coupling).
# The solver library depends only on toml++, fmt/spdlog, OpenMP (and CUDA when found).
# Front-ends (catalyst/, gui/) are optional and depend on the solver, never the reverse.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(CAISSON_ENABLE_CUDA "Build the CUDA backend when nvcc is found" ON)
option(CAISSON_ENABLE_CATALYST "Build the ParaView Catalyst adaptor when ParaView is found" ON)
option(CAISSON_ENABLE_GUI "Build caisson-gui when ImGui/GLFW/OSMesa are found" ON)
option(CAISSON_BUILD_TESTS "Build the tests" ON)
option(CAISSON_NATIVE "Tune host code for this CPU (-march=native)" ON)
option(CAISSON_FUZZ "Build the libFuzzer targets (tests/fuzz; clang, the fuzz preset)" OFF)
set(CAISSON_ENABLE_MPI AUTO CACHE STRING "Distribute over ranks with MPI: AUTO (when Open MPI is found), ON or OFF")
set_property(CACHE CAISSON_ENABLE_MPI PROPERTY STRINGS AUTO ON OFF)
set(CAISSON_FUZZ_RUNS 100000 CACHE STRING "inputs per fuzz target in its ctest test")

include(cmake/CaissonCuda.cmake)

find_package(OpenMP REQUIRED COMPONENTS CXX)
include(cmake/CaissonDeps.cmake)   # fmt, toml++, CLI11: Debian packages, or their headers (GPU machine)
include(cmake/CaissonMpi.cmake)    # sets CAISSON_HAVE_MPI (solver/parallel/mpi_communicator.cpp)

add_subdirectory(solver)
if(CAISSON_ENABLE_GUI)
  add_subdirectory(gui)
endif()
if(CAISSON_ENABLE_CATALYST)
  add_subdirectory(catalyst)  # sets CAISSON_HAVE_CATALYST
endif()

if(CAISSON_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CAISSON_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
