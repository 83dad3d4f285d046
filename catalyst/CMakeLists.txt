# The ParaView Catalyst adaptor (legacy Catalyst API, Debian's ParaView 5.11): built when ParaView is
# found. It is a shared library that `caisson` loads at run time for --catalyst only (loader.hpp):
# linking ParaView into the executable would cost every start of caisson ~5 s. The solver never
# depends on it, and the library needs no solver symbols (only its headers: inline and virtual calls).
include(${CMAKE_CURRENT_SOURCE_DIR}/CaissonParaView.cmake)
caisson_find_paraview()
set(CAISSON_HAVE_CATALYST ${CAISSON_HAVE_CATALYST} PARENT_SCOPE)
if(NOT CAISSON_HAVE_CATALYST)
  return()
endif()

add_library(caisson_catalyst SHARED
  adaptor.cpp
  fluid_channel.cpp
  bucket_channel.cpp
  particles_channel.cpp
  contacts_channel.cpp
)
target_include_directories(caisson_catalyst PUBLIC ${PROJECT_SOURCE_DIR}
  $<TARGET_PROPERTY:caisson_solver,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(caisson_catalyst PUBLIC CAISSON_HAVE_CATALYST=1
  $<TARGET_PROPERTY:caisson_solver,INTERFACE_COMPILE_DEFINITIONS>)
# ParaView's Python modules leave libpython to the final link (Debian links it into none of them), so the
# library names it itself: dlopen needs the library to bring everything along.
if(NOT TARGET Python3::Python)
  find_package(Python3 REQUIRED COMPONENTS Development)
endif()
if(TARGET caisson::fmt)  # the project's fmt target (package or header-only), else the package's
  set(_caisson_fmt caisson::fmt)
else()
  set(_caisson_fmt fmt::fmt)
endif()
target_link_libraries(caisson_catalyst
  PUBLIC ${_caisson_fmt}
  PRIVATE ParaView::Catalyst ParaView::PythonCatalyst VTK::CommonDataModel VTK::CommonCore VTK::ParallelCore
          Python3::Python)
target_link_options(caisson_catalyst PRIVATE -Wl,--no-undefined)  # self-contained: loadable by dlopen
target_compile_options(caisson_catalyst PRIVATE -Wall -Wextra)

# caisson: the headless helper (no VTK) and the loader, which finds the library where it was built.
target_sources(caisson PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/headless.cpp)
target_include_directories(caisson PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(caisson PRIVATE CAISSON_HAVE_CATALYST=1
  CAISSON_CATALYST_MODULE="$<TARGET_FILE:caisson_catalyst>")
target_link_libraries(caisson PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(caisson caisson_catalyst)
