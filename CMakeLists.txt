cmake_minimum_required(VERSION 3.20)
project(baker VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BAKER_WERROR "Treat warnings in baker's own targets as errors" OFF)
set(BAKER_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined")
option(BAKER_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(BAKER_BENCH "Build the Google Benchmark targets" ON)

if(BAKER_SANITIZE)
  add_compile_options(-fsanitize=${BAKER_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${BAKER_SANITIZE})
endif()

if(BAKER_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(PkgConfig REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(glm REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)

# Debian's OpenImageIO target names /usr/include/opencv4, which exists only with libopencv-dev;
# CMake refuses targets with missing include paths, so drop that entry (see shared/DEPS.md).
foreach(prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
  get_target_property(dirs OpenImageIO::OpenImageIO ${prop})
  if(dirs)
    list(FILTER dirs EXCLUDE REGEX "opencv4")
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${prop} "${dirs}")
  endif()
endforeach()

function(baker_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wshadow)
  if(BAKER_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# The pipeline as one library that the CLI and the tests both link (STYLE.md: main is thin).
add_library(baker_core STATIC
  src/common/error.cpp
  src/common/parallel.cpp
  src/level/gltf_loader.cpp
  src/level/quake_map.cpp
  src/level/wad.cpp
  src/level/texture.cpp
  src/level/solid_index.cpp
  src/surface/surface.cpp
  src/patch/patch.cpp
  src/patch/refine.cpp
  src/hemicube/delta_ff.cpp
  src/hemicube/formfactors.cpp
  src/hemicube/raster.cpp
  src/hemicube/patch_bvh.cpp
  src/hemicube/osmesa.cpp
  src/hemicube/raycast.cpp
  src/hemicube/rayshot.cpp
  src/solver/solver.cpp
  src/solver/hierarchical.cpp
  src/light/punctual.cpp
  src/light/sun.cpp
  src/light/emitter.cpp
  src/light/sources.cpp
  src/common/contour.cpp
  src/patch/sampling.cpp
  src/plan/plan.cpp
  src/pipeline/pipeline.cpp
  src/app/report.cpp
  src/bspray/occluder.cpp
  src/bspray/embree_occluder.cpp
  src/bspray/embree_patch_scene.cpp
  src/bspray/bsp.cpp
  src/bspray/portals.cpp
  src/bspray/cells.cpp
  src/bspray/seal.cpp
  src/bspray/leakfile.cpp
  src/app/info.cpp
  src/app/formfactors_cmd.cpp
  src/app/progress.cpp
  src/app/bake.cpp
  src/app/plot.cpp
  src/app/sweep.cpp
  src/app/reference_cmd.cpp
  src/reference/pathtrace.cpp
  src/common/atomic_file.cpp
  src/common/module.cpp
  src/common/gl_api.cpp
  src/lightmap/lightmap.cpp
  src/lightmap/layout.cpp
  src/lightmap/field.cpp
  src/lightmap/texels.cpp
  src/lightmap/gather.cpp
  src/lightmap/dilate.cpp
  src/lightmap/atlas.cpp
  src/lightmap/outputs.cpp
  src/lightmap/preview.cpp
  src/lightmap/seams.cpp
)
target_include_directories(baker_core PUBLIC src)
target_link_libraries(baker_core PUBLIC glm::glm nlohmann_json::nlohmann_json fmt::fmt Threads::Threads
  ${CMAKE_DL_LIBS} PRIVATE TinyGLTF::TinyGLTF OpenMeshCore embree)
baker_warnings(baker_core)

# Every call to OpenImageIO, in a module loaded at run time (src/common/module.h: linking it
# costs every process 0.36 s of dynamic loading). Built beside the executable, where it is
# looked for first; BAKER_MODULE_DIR is where the tests, built elsewhere, find it.
add_library(baker_image_io MODULE src/lightmap/image_io_module.cpp)
target_include_directories(baker_image_io PRIVATE src)
target_link_libraries(baker_image_io PRIVATE OpenImageIO::OpenImageIO)
set_target_properties(baker_image_io PROPERTIES PREFIX "lib"
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR} CXX_VISIBILITY_PRESET hidden)
baker_warnings(baker_image_io)
add_dependencies(baker_core baker_image_io)
target_compile_definitions(baker_core PRIVATE BAKER_MODULE_DIR="${CMAKE_BINARY_DIR}")
# OSMesa is loaded at run time too (src/common/gl_api.h): its headers at build time, the
# library pkg-config found at run time.
target_include_directories(baker_core SYSTEM PRIVATE ${OSMESA_INCLUDE_DIRS})
target_compile_definitions(baker_core PRIVATE BAKER_OSMESA_LIBRARY="${pkgcfg_lib_OSMESA_OSMesa}")

# CLI11 is heavy to compile: it lives in this one translation unit.
add_library(baker_cli STATIC src/app/cli.cpp)
target_link_libraries(baker_cli PUBLIC baker_core PRIVATE CLI11::CLI11)
baker_warnings(baker_cli)

add_executable(baker apps/baker/main.cpp)
target_link_libraries(baker PRIVATE baker_cli)
baker_warnings(baker)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(BAKER_FUZZ)
  add_subdirectory(fuzz)
endif()
if(BAKER_BENCH AND BUILD_TESTING)
  add_subdirectory(bench)
endif()
