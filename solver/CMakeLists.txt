# The solver library: no VTK, Catalyst or ImGui here.
add_library(caisson_solver
  backend/backend.cpp
  core/toml_reader.cpp
  core/scene.cpp
  core/scene_particles.cpp
  grains/dem_system.cpp
  grains/grains_cpu.cpp
  grains/dem_distributed.cpp
  grains/bed.cpp
  grains/bed_command.cpp
  domain/setup.cpp
  domain/decomposition.cpp
  parallel/serial_communicator.cpp
  fluid/fluid_solver.cpp
  fluid/fluid_cpu.cpp
  backend/bandwidth_cpu.cpp
  sim/simulation.cpp
  sim/replay.cpp
  sim/piping.cpp
  io/checkpoint.cpp
  validate/registry.cpp
  validate/result.cpp
  validate/fluid_cases.cpp
  validate/dem_cases.cpp
  validate/coupling_cases.cpp
  validate/reference.cpp
  validate/darcy.cpp
  validate/bed_field.cpp
  validate/bucket_cases.cpp
  coupling/coupled.cpp
  bench/lbm_bench.cpp
  bench/dem_bench.cpp
  bench/coupled_bench.cpp
  bench/stability_bench.cpp
  bench/accuracy_bench.cpp
  bench/mpi_bench.cpp
)
target_compile_definitions(caisson_solver PRIVATE
  CAISSON_PLOT_SCRIPT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/plots/plot_series.py"
  CAISSON_STABILITY_PLOT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/plots/plot_stability.py"
  CAISSON_ACCURACY_PLOT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/plots/plot_accuracy.py"
  CAISSON_REFERENCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}/data/reference")
target_include_directories(caisson_solver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caisson_solver PUBLIC OpenMP::OpenMP_CXX caisson::fmt caisson::tomlpp)
target_compile_options(caisson_solver PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
# Eigen (header-only) for the Darcy oracle's sparse solver (validate/darcy.cpp): Debian's libeigen3-dev, or an
# eigen3/ folder of headers in CAISSON_DEPS_DIR on the GPU machine.
find_package(Eigen3 3.3 QUIET NO_MODULE)
if(Eigen3_FOUND)
  target_link_libraries(caisson_solver PRIVATE Eigen3::Eigen)
else()
  find_path(CAISSON_EIGEN_INCLUDE Eigen/Sparse HINTS ${CAISSON_DEPS_DIR} PATH_SUFFIXES eigen3 REQUIRED)
  target_include_directories(caisson_solver SYSTEM PRIVATE ${CAISSON_EIGEN_INCLUDE})
  message(STATUS "Caisson: Eigen headers from ${CAISSON_EIGEN_INCLUDE}")
endif()
# Checkpoints (io/checkpoint.cpp) need HDF5's C library; without it --checkpoint-every/--restart exit 4.
find_package(HDF5 COMPONENTS C)
if(HDF5_FOUND)
  target_compile_definitions(caisson_solver PUBLIC CAISSON_HAVE_HDF5=1)
  target_include_directories(caisson_solver PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(caisson_solver PRIVATE ${HDF5_C_LIBRARIES})
  message(STATUS "Caisson: checkpoints with HDF5 ${HDF5_VERSION}")
else()
  message(STATUS "Caisson: HDF5 not found, checkpoints disabled")
endif()
if(CAISSON_NATIVE)
  target_compile_options(caisson_solver PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-march=native>)
endif()
if(CAISSON_HAVE_CUDA)
  target_sources(caisson_solver PRIVATE backend/backend_cuda.cu backend/bandwidth_cuda.cu fluid/fluid_cuda.cu grains/grains_cuda.cu)
  target_compile_definitions(caisson_solver PUBLIC CAISSON_HAVE_CUDA=1)
  target_link_libraries(caisson_solver PUBLIC CUDA::cudart)
  target_compile_options(caisson_solver PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --extended-lambda -Xptxas=-warn-spills -lineinfo>)
  set_target_properties(caisson_solver PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON)
endif()
# The ranks of a distributed run (parallel/communicator.hpp): MPI_COMM_WORLD with MPI, one rank without.
if(CAISSON_HAVE_MPI)
  target_sources(caisson_solver PRIVATE parallel/mpi_communicator.cpp)
  target_link_libraries(caisson_solver PRIVATE MPI::MPI_CXX)
  set_source_files_properties(parallel/mpi_communicator.cpp PROPERTIES COMPILE_DEFINITIONS
                              "OMPI_SKIP_MPICXX=1;MPICH_SKIP_MPICXX=1")  # the C API only
  target_compile_definitions(caisson_solver PUBLIC CAISSON_HAVE_MPI=1)
else()
  target_sources(caisson_solver PRIVATE parallel/world_serial.cpp)
endif()

add_executable(caisson app/main.cpp)
target_link_libraries(caisson PRIVATE caisson_solver caisson::cli11)
if(CAISSON_NATIVE)
  target_compile_options(caisson PRIVATE -march=native)
endif()
