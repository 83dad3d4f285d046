# caisson-gui: Dear ImGui front-end. Built only when ImGui is found, with
#   caisson-gui           GLFW window, OpenGL 3.3 through libGL (needs GLFW + OpenGL)
#   caisson-gui-headless  OSMesa off-screen rendering (needs OSMesa)
# Two executables because one process must not link both GL stacks; `caisson-gui --headless` execs the second.
# The session (solver thread, snapshots, run directory) is caisson_gui_session and has no GL in it.
set(CAISSON_HAVE_GUI OFF PARENT_SCOPE)
set(CAISSON_HAVE_GUI_HEADLESS OFF PARENT_SCOPE)
pkg_check_modules(IMGUI IMPORTED_TARGET imgui)
if(NOT IMGUI_FOUND)
  message(STATUS "Caisson: ImGui not found (libimgui-dev), caisson-gui OFF")
  return()
endif()
pkg_check_modules(OSMESA IMPORTED_TARGET osmesa)
pkg_check_modules(GLFW IMPORTED_TARGET glfw3)
find_package(OpenGL COMPONENTS OpenGL)
set(IMGUI_BACKENDS /usr/share/doc/libimgui-dev/examples/backends)
find_path(IMGUI_BACKEND_SOURCES imgui_impl_opengl3.cpp PATHS ${IMGUI_BACKENDS} NO_DEFAULT_PATH)
find_path(IMGUI_BACKEND_HEADERS imgui_impl_opengl3.h PATHS /usr/include/imgui/backends NO_DEFAULT_PATH)
if(NOT IMGUI_BACKEND_SOURCES OR NOT IMGUI_BACKEND_HEADERS)
  message(STATUS "Caisson: ImGui backend sources not found, caisson-gui OFF")
  return()
endif()

add_library(caisson_gui_session STATIC session.cpp)
target_include_directories(caisson_gui_session PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(caisson_gui_session PUBLIC caisson_solver CLI11::CLI11)
target_compile_options(caisson_gui_session PRIVATE -Wall -Wextra)

# The panels: ImGui and GL 1.1 calls only (textures, read-back); the GL symbols come from the executable's GL.
add_library(caisson_gui_frontend STATIC frontend.cpp)
target_include_directories(caisson_gui_frontend PUBLIC /usr/include/imgui)
target_link_libraries(caisson_gui_frontend PUBLIC caisson_gui_session PkgConfig::IMGUI)
target_compile_options(caisson_gui_frontend PRIVATE -Wall -Wextra)

if(OSMESA_FOUND)
  # ImGui's OpenGL 3 renderer without its own loader: OSMesa exports the core functions (ECOSYSTEM.md).
  add_library(caisson_imgui_gl3_headless OBJECT ${IMGUI_BACKEND_SOURCES}/imgui_impl_opengl3.cpp)
  target_include_directories(caisson_imgui_gl3_headless PRIVATE ${IMGUI_BACKEND_HEADERS} /usr/include/imgui)
  target_compile_options(caisson_imgui_gl3_headless PRIVATE
    -DIMGUI_IMPL_OPENGL_LOADER_CUSTOM -DGL_GLEXT_PROTOTYPES "SHELL:-include GL/gl.h" "SHELL:-include GL/glext.h")
  add_executable(caisson-gui-headless main_headless.cpp $<TARGET_OBJECTS:caisson_imgui_gl3_headless>)
  target_link_libraries(caisson-gui-headless PRIVATE caisson_gui_frontend PkgConfig::OSMESA)
  set(CAISSON_HAVE_GUI_HEADLESS ON PARENT_SCOPE)
  set(CAISSON_HAVE_GUI ON PARENT_SCOPE)
else()
  message(STATUS "Caisson: OSMesa not found (libosmesa6-dev), caisson-gui-headless OFF")
endif()

if(GLFW_FOUND AND OpenGL_OpenGL_FOUND)
  # A separate object library so that the loader flags of the headless build do not leak here.
  add_library(caisson_imgui_gl3_window OBJECT ${IMGUI_BACKEND_SOURCES}/imgui_impl_opengl3.cpp
                                              ${IMGUI_BACKEND_SOURCES}/imgui_impl_glfw.cpp)
  target_include_directories(caisson_imgui_gl3_window PRIVATE ${IMGUI_BACKEND_HEADERS} /usr/include/imgui)
  target_link_libraries(caisson_imgui_gl3_window PRIVATE PkgConfig::GLFW)
  add_executable(caisson-gui main_window.cpp $<TARGET_OBJECTS:caisson_imgui_gl3_window>)
  target_link_libraries(caisson-gui PRIVATE caisson_gui_frontend PkgConfig::GLFW OpenGL::OpenGL ${CMAKE_DL_LIBS})
  set(CAISSON_HAVE_GUI ON PARENT_SCOPE)
else()
  message(STATUS "Caisson: GLFW or OpenGL not found (libglfw3-dev), the caisson-gui window OFF")
endif()
