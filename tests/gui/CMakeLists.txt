# caisson-gui tests (only when the front-end is built): the session without GL, and the headless front-end
# end to end with its frame checked on pixels.
caisson_test(test_gui_steering unit test_gui_steering.cpp)
target_link_libraries(test_gui_steering PRIVATE caisson_gui_session)
target_compile_definitions(test_gui_steering PRIVATE CAISSON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(CAISSON_HAVE_GUI_HEADLESS AND TARGET caisson-gui)
  pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
  add_executable(check_frame check_frame.cpp)
  target_include_directories(check_frame PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(check_frame PRIVATE PkgConfig::STB)
  add_test(NAME gui_headless COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/gui_headless.sh $<TARGET_FILE:caisson-gui>
           $<TARGET_FILE:caisson-gui-headless> $<TARGET_FILE:caisson> $<TARGET_FILE:check_frame> ${PROJECT_SOURCE_DIR})
  set_tests_properties(gui_headless PROPERTIES LABELS unit TIMEOUT 240)
  add_test(NAME gui_grains COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/gui_grains.sh $<TARGET_FILE:caisson-gui-headless>
           $<TARGET_FILE:check_frame> $<TARGET_FILE:caisson> ${PROJECT_SOURCE_DIR})
  set_tests_properties(gui_grains PROPERTIES LABELS unit TIMEOUT 120)
endif()

# The window executable too, where an X server can be faked (xvfb-run; llvmpipe through GLX).
find_program(XVFB_RUN xvfb-run)
if(XVFB_RUN AND TARGET caisson-gui AND TARGET check_frame)
  add_test(NAME gui_window_xvfb COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/gui_window.sh ${XVFB_RUN}
           $<TARGET_FILE:caisson-gui> $<TARGET_FILE:check_frame> ${PROJECT_SOURCE_DIR})
  set_tests_properties(gui_window_xvfb PROPERTIES LABELS unit TIMEOUT 120 RESOURCE_LOCK xvfb)  # one Xvfb at a time
endif()
