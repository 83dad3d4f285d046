# Catalyst tests: real ParaView. Rendering runs under xvfb-run (caisson starts it itself when DISPLAY is
# unset; the scripts call it for pvbatch). Built only when the adaptor is.
if(NOT CAISSON_HAVE_CATALYST)
  return()
endif()

add_executable(test_catalyst_channels test_catalyst_channels.cpp)
target_link_libraries(test_catalyst_channels PRIVATE caisson_solver caisson_catalyst GTest::gtest GTest::gtest_main)
target_compile_definitions(test_catalyst_channels PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           CAISSON_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
# Every test here starts an Xvfb server: one at a time (two starting together raced for the display).
gtest_discover_tests(test_catalyst_channels PROPERTIES LABELS unit RESOURCE_LOCK xvfb DISCOVERY_TIMEOUT 60)

# Both pipelines in situ on the demo scene, their images checked, then again in pvbatch on the extracts.
add_test(NAME catalyst_pipelines COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pipelines_test.sh
         $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/pipelines)
# The grain pipelines (piping channels, contact network, hydrodynamic forces) on a small coupled scene, the same way,
# as two tests: in situ, then (a fixture on its run) the replay in pvbatch.
add_test(NAME catalyst_grain_pipelines COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/grain_pipelines_test.sh
         $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/grain_pipelines insitu)
add_test(NAME catalyst_grain_pipelines_offline COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/grain_pipelines_test.sh
         $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/grain_pipelines offline)
set_tests_properties(catalyst_grain_pipelines PROPERTIES FIXTURES_SETUP catalyst_grain_run)
set_tests_properties(catalyst_grain_pipelines_offline PROPERTIES FIXTURES_REQUIRED catalyst_grain_run)
# A pipeline that fails: the Python error shown, exit 2, outputs kept; no display and no xvfb-run: exit 4.
add_test(NAME catalyst_errors COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/errors_test.sh
         $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/errors)
set_tests_properties(catalyst_pipelines catalyst_grain_pipelines catalyst_grain_pipelines_offline catalyst_errors
                     PROPERTIES LABELS unit TIMEOUT 300 RESOURCE_LOCK xvfb)
# Under mpirun (2 ranks, oversubscribed): one piece per rank, checked by the pipeline on every rank and against the
# single run (fluid points, grains, contacts, the wall), and rank 0's composited image; a failing check and mpirun
# without a display exit 2. Registered when MPI is built (CAISSON_MPIRUN: tests/CMakeLists.txt).
if(CAISSON_HAVE_MPI)
  string(REPLACE ";" " " _caisson_mpirun_line "${CAISSON_MPIRUN}")
  add_test(NAME catalyst_mpi_pieces COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi_pieces_test.sh
           $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/mpi_pieces "${_caisson_mpirun_line}")
  set_tests_properties(catalyst_mpi_pieces PROPERTIES LABELS "unit;validation" PROCESSORS 2 TIMEOUT 900
                       RESOURCE_LOCK xvfb ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
endif()
