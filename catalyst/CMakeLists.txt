# The ParaView Catalyst adaptor (legacy Catalyst API, Debian's ParaView 5.11): built when ParaView is
# found, linked into `caisson`. The solver never depends on it.
include(${CMAKE_CURRENT_SOURCE_DIR}/CaissonParaView.cmake)
caisson_find_paraview()
set(CAISSON_HAVE_CATALYST ${CAISSON_HAVE_CATALYST} PARENT_SCOPE)
if(NOT CAISSON_HAVE_CATALYST)
  return()
endif()

add_library(caisson_catalyst STATIC
  adaptor.cpp
  fluid_channel.cpp
  bucket_channel.cpp
  headless.cpp
)
target_include_directories(caisson_catalyst PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(caisson_catalyst
  PUBLIC caisson_solver
  PRIVATE ParaView::Catalyst ParaView::PythonCatalyst VTK::CommonDataModel VTK::CommonCore)
target_compile_definitions(caisson_catalyst PUBLIC CAISSON_HAVE_CATALYST=1)
target_compile_options(caisson_catalyst PRIVATE -Wall -Wextra)

target_link_libraries(caisson PRIVATE caisson_catalyst)
