# Finds Debian's ParaView 5.11 (legacy Catalyst API) and sets CAISSON_HAVE_CATALYST.
#
# ParaView's exported VTK targets name dependencies (MPI, Freetype, GLEW, LibXml2, X11, Boost, HDF5,
# netCDF) that must exist as targets before find_package(ParaView) or generation fails; two of them
# (hdf5::hdf5_hl, NetCDF::NetCDF) are not defined by the packages' own CMake files, so we define them.
# Debian packages: paraview-dev python3-paraview libfreetype-dev libglew-dev libxml2-dev libnetcdf-dev
# libx11-dev libboost-dev libhdf5-openmpi-dev libopenmpi-dev (and xvfb xauth to render headless).
set(CAISSON_HAVE_CATALYST OFF)

function(_caisson_paraview_missing what)
  message(STATUS "Caisson: Catalyst adaptor OFF (${what} not found)")
endfunction()

macro(caisson_find_paraview)
  # Global imported targets: the tests (another directory) link the adaptor too.
  set(CMAKE_FIND_PACKAGE_TARGETS_GLOBAL ON)
  # The dependencies first (quietly: absent ones just switch the adaptor off), then ParaView itself.
  find_package(MPI QUIET COMPONENTS C)
  find_package(Freetype QUIET)
  find_package(GLEW QUIET)
  find_package(LibXml2 QUIET)
  find_package(X11 QUIET)
  find_package(Boost QUIET)
  find_package(HDF5 QUIET COMPONENTS C HL)
  find_package(netCDF CONFIG QUIET)
  find_package(ParaView 5.9 QUIET COMPONENTS Catalyst PythonCatalyst)
  if(NOT ParaView_FOUND)
    _caisson_paraview_missing("ParaView with Catalyst and PythonCatalyst")
  else()
    set(_caisson_pv_ok ON)
    foreach(_dep MPI_C Freetype GLEW LibXml2 X11 Boost HDF5 netCDF)
      if(NOT ${_dep}_FOUND)
        _caisson_paraview_missing("${_dep} (a dependency of ParaView's VTK)")
        set(_caisson_pv_ok OFF)
      endif()
    endforeach()
    if(_caisson_pv_ok)
      if(NOT TARGET hdf5::hdf5_hl)
        add_library(hdf5::hdf5_hl INTERFACE IMPORTED GLOBAL)
        target_link_libraries(hdf5::hdf5_hl INTERFACE ${HDF5_HL_LIBRARIES})
      endif()
      if(NOT TARGET NetCDF::NetCDF)
        add_library(NetCDF::NetCDF INTERFACE IMPORTED GLOBAL)
        target_link_libraries(NetCDF::NetCDF INTERFACE netCDF::netcdf)
      endif()
      set(CAISSON_HAVE_CATALYST ON)
      message(STATUS "Caisson: Catalyst adaptor ON (ParaView ${ParaView_VERSION}, legacy Catalyst API)")
    endif()
  endif()
  set(CMAKE_FIND_PACKAGE_TARGETS_GLOBAL OFF)
endmacro()
