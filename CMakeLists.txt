cmake_minimum_required(VERSION 3.25)
project(toonfem VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Physically based cartoon deformation: co-rotational FEM with squash and stretch")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(TOONFEM_BUILD_TESTS  "Build the test suite"                      ON)
option(TOONFEM_BUILD_BENCH  "Build the benchmarks (Google Benchmark, Bullet peer)" ON)
option(TOONFEM_BUILD_APPS   "Build the toonfem command line and its plugins (the mesher plugin links gmsh: GPL)" ON)
option(TOONFEM_BUILD_VIEWER "Build the interactive viewer"              OFF)
option(TOONFEM_SANITIZE     "Build with address and undefined-behaviour sanitizers" OFF)
option(TOONFEM_WITH_CHOLMOD "Sparse factorisations with CHOLMOD (SuiteSparse; its supernodal module is GPL)" ON)
option(TOONFEM_NATIVE       "Compile the library for this machine's instruction set (-march=native)" ON)
option(TOONFEM_BUILD_FUZZERS "Build the libFuzzer targets (clang; see docs/robustness.md)" OFF)

if(TOONFEM_SANITIZE)
  # ASan, and UBSan's checks for what can go wrong in this code: integer overflow and shifts, a
  # huge double converted to an integer, division by zero, array bounds, a missing return, bad
  # bool or enum values. UBSan's null, alignment, pointer-overflow and vptr checks are left out:
  # they double the compile time of the Eigen-heavy sources (docs/robustness.md has the figures)
  # and ASan stops a null or stray dereference itself. Any report stops the program: a finding
  # fails its test.
  set(TOONFEM_SANITIZERS "address,signed-integer-overflow,shift,float-cast-overflow,integer-divide-by-zero,bounds,return,unreachable,bool,enum,vla-bound,builtin"
      CACHE STRING "the -fsanitize= list of TOONFEM_SANITIZE")
  add_compile_options(-fsanitize=${TOONFEM_SANITIZERS} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${TOONFEM_SANITIZERS})
endif()
if(TOONFEM_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TOONFEM_BUILD_FUZZERS needs clang (libFuzzer); the sanitize preset uses clang++")
  endif()
  # Coverage for the fuzzers in every library they call; the fuzz binaries add libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
  add_link_options(-fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# GCC 12 reports Eigen's AVX-512 packet stores into 3-vectors and libstdc++'s string copies as
# out of bounds (-Warray-bounds, -Wstringop-overread, -Wrestrict: known false positives there); the
# sanitize preset (clang, ASan + UBSan) checks the real bounds.
set(TOONFEM_WARNINGS -Wall -Wextra -Wpedantic -Wno-missing-field-initializers
    $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized -Wno-array-bounds -Wno-stringop-overread -Wno-restrict>)
# The element kernels are vectorised across elements (Eigen packets); -march=native lets them use
# the widest vectors of the build machine. Code built with and without it (the library and an
# application, say) must agree on Eigen's ABI, so on every target that sees our headers the
# alignment of fixed-size types is pinned to 16 bytes (Eigen vectorises with unaligned loads above
# that) and heap blocks always use Eigen's own aligned allocator, which records the block it came
# from: without that, an AVX-512 unit (64-byte blocks, own allocator) and an SSE unit (16-byte
# blocks, plain malloc) free each other's vectors with the wrong function.
set(TOONFEM_EIGEN_ABI EIGEN_MAX_ALIGN_BYTES=16 EIGEN_MAX_STATIC_ALIGN_BYTES=16 EIGEN_MALLOC_ALREADY_ALIGNED=0)
set(TOONFEM_ARCH_FLAGS "")
if(TOONFEM_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native TOONFEM_HAS_MARCH_NATIVE)
  if(TOONFEM_HAS_MARCH_NATIVE)
    set(TOONFEM_ARCH_FLAGS -march=native)
  endif()
endif()

if(TOONFEM_WITH_CHOLMOD)
  find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
  find_library(CHOLMOD_LIBRARY NAMES cholmod)
  if(CHOLMOD_INCLUDE_DIR AND CHOLMOD_LIBRARY)
    message(STATUS "toonfem: CHOLMOD ${CHOLMOD_LIBRARY}")
  else()
    message(WARNING "CHOLMOD not found (Debian: libsuitesparse-dev): factorisations use Eigen's simplicial LLT")
    set(TOONFEM_WITH_CHOLMOD OFF)
  endif()
endif()

# ---- toonfem::core — Eigen only: no GL, no files, no GPL code. -------------------------------
add_library(toonfem_core
  src/math/rotation.cpp
  src/math/mass_properties.cpp
  src/mesh/tet_mesh.cpp
  src/mesh/primitives.cpp
  src/mesh/embedding.cpp
  src/fem/material.cpp
  src/fem/tet_kernels.cpp
  src/fem/rest_model.cpp
  src/fem/element_lanes.cpp
  src/solve/pcg.cpp
  src/solve/constraints.cpp
  src/solve/shared_solver_data.cpp
  src/solve/node_block_matrix.cpp
  src/solve/element_rotation_system.cpp
  src/solve/capacitance.cpp
  src/solve/split_system.cpp
  src/solve/warm_start.cpp
  src/solve/global_rotation_system.cpp
  src/solve/solvers.cpp
  src/collide/body_contact.cpp
  src/collide/contact_solver.cpp
  src/collide/geometry.cpp
  src/collide/ground_plane.cpp
  src/collide/obstacle.cpp
  src/collide/sphere_tree.cpp
  src/control/squash_stretch_settings.cpp
  src/control/deformation_control.cpp
  src/control/stretch.cpp
  src/control/squash.cpp
  src/control/drag.cpp
  src/control/anticipation.cpp
  src/control/follow_through.cpp
  src/control/goal_shapes.cpp
  src/control/body_control.cpp
  src/world/energy_monitor.cpp
  src/world/body.cpp
  src/world/sleep.cpp
  src/world/world.cpp
  src/parallel/executor.cpp
  src/solve/node_cholesky.cpp
)
add_library(toonfem::core ALIAS toonfem_core)
set_target_properties(toonfem_core PROPERTIES EXPORT_NAME core OUTPUT_NAME toonfem_core)
target_include_directories(toonfem_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(toonfem_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_definitions(toonfem_core PUBLIC ${TOONFEM_EIGEN_ABI})
target_compile_options(toonfem_core PRIVATE ${TOONFEM_WARNINGS} ${TOONFEM_ARCH_FLAGS})
if(TOONFEM_WITH_CHOLMOD)
  target_include_directories(toonfem_core PRIVATE ${CHOLMOD_INCLUDE_DIR})
  target_link_libraries(toonfem_core PRIVATE ${CHOLMOD_LIBRARY})
  target_compile_definitions(toonfem_core PRIVATE TOONFEM_HAVE_CHOLMOD)
endif()
target_compile_features(toonfem_core PUBLIC cxx_std_20)

# ---- toonfem::io — mesh files, surfaces (assimp), scenes (JSON), run outputs. ---------------
find_package(nlohmann_json 3 REQUIRED)
find_package(assimp REQUIRED)
add_library(toonfem_io
  src/io/line_reader.cpp
  src/io/tetgen.cpp
  src/io/gmsh_msh.cpp
  src/io/vtk.cpp
  src/io/surface.cpp
  src/io/mesh_file.cpp
  src/io/atomic_file.cpp
  src/io/interrupt.cpp
  src/io/output_folder.cpp
  src/scene/scene.cpp
  src/scene/run.cpp
  src/io/animation_export.cpp
  src/io/gltf_export.cpp
  src/io/vtu_export.cpp
  src/scene/appearance.cpp
  src/scene/render_style.cpp
)
add_library(toonfem::io ALIAS toonfem_io)
set_target_properties(toonfem_io PROPERTIES EXPORT_NAME io OUTPUT_NAME toonfem_io)
target_include_directories(toonfem_io PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(toonfem_io PUBLIC toonfem_core PRIVATE nlohmann_json::nlohmann_json assimp::assimp)
target_compile_options(toonfem_io PRIVATE ${TOONFEM_WARNINGS})

# ---- toonfem::mesher — surface to tets with gmsh. Linking it makes a binary GPL. -------------
find_path(GMSH_INCLUDE_DIR gmsh.h)
find_library(GMSH_LIBRARY NAMES gmsh)
if(GMSH_INCLUDE_DIR AND GMSH_LIBRARY)
  add_library(toonfem_mesher src/mesher/gmsh_mesher.cpp)
  add_library(toonfem::mesher ALIAS toonfem_mesher)
  target_include_directories(toonfem_mesher PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> PRIVATE ${GMSH_INCLUDE_DIR})
  target_link_libraries(toonfem_mesher PUBLIC toonfem_core PRIVATE ${GMSH_LIBRARY})
  target_compile_options(toonfem_mesher PRIVATE ${TOONFEM_WARNINGS})
  set(TOONFEM_HAVE_GMSH ON)
else()
  message(WARNING "gmsh not found: 'toonfem mesh' cannot tetrahedralise surfaces")
  set(TOONFEM_HAVE_GMSH OFF)
endif()

# ---- toonfem::render — OpenGL (EGL headless or a window), PNG, MP4 (libav*). ----------------
option(TOONFEM_BUILD_RENDER "Build the renderer (OpenGL/EGL, libpng, libavcodec)" ON)
if(TOONFEM_BUILD_RENDER)
  find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
  find_package(PNG REQUIRED)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)
  add_library(toonfem_render
    src/render/image.cpp
    src/render/egl_context.cpp
    src/render/renderer.cpp
    src/render/scene_geometry.cpp
    src/render/video_writer.cpp
    src/render/run_output.cpp
  )
  add_library(toonfem::render ALIAS toonfem_render)
  set_target_properties(toonfem_render PROPERTIES EXPORT_NAME render OUTPUT_NAME toonfem_render)
  target_include_directories(toonfem_render PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(toonfem_render PUBLIC toonfem_core toonfem_io PRIVATE OpenGL::OpenGL OpenGL::EGL PNG::PNG PkgConfig::LIBAV)
  target_compile_options(toonfem_render PRIVATE ${TOONFEM_WARNINGS})
endif()

# ---- Python bindings (pybind11): `import toonfem`. -------------------------------------------
option(TOONFEM_BUILD_PYTHON "Build the Python module (pybind11)" ON)
if(TOONFEM_BUILD_PYTHON)
  # Debian's interpreter by default: numpy, pytest and pybind11 come from its packages.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.6 CONFIG)
  if(Python3_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(WARNING "Python 3 development files or pybind11 not found: no Python module")
  endif()
endif()

if(TOONFEM_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(TOONFEM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TOONFEM_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# ---- find_package(toonfem) -----------------------------------------------------------------
# One export set per library, so that toonfem::core asks for Eigen alone; io and render are
# loaded when their dependencies are found (cmake/toonfemConfig.cmake.in).
include(CMakePackageConfigHelpers)
set(TOONFEM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/toonfem)
install(TARGETS toonfem_core EXPORT toonfemCoreTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS toonfem_io EXPORT toonfemIoTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT toonfemCoreTargets NAMESPACE toonfem:: DESTINATION ${TOONFEM_CMAKE_DIR})
install(EXPORT toonfemIoTargets NAMESPACE toonfem:: DESTINATION ${TOONFEM_CMAKE_DIR})
if(TOONFEM_BUILD_RENDER)
  # The renderer with its headers (without the library, its headers are left out too).
  install(TARGETS toonfem_render EXPORT toonfemRenderTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT toonfemRenderTargets NAMESPACE toonfem:: DESTINATION ${TOONFEM_CMAKE_DIR})
  install(DIRECTORY include/toonfem DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN "mesher" EXCLUDE)
else()
  install(DIRECTORY include/toonfem DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN "mesher" EXCLUDE PATTERN "render" EXCLUDE)
endif()
configure_package_config_file(cmake/toonfemConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/toonfemConfig.cmake INSTALL_DESTINATION ${TOONFEM_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/toonfemConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/toonfemConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/toonfemConfigVersion.cmake
        DESTINATION ${TOONFEM_CMAKE_DIR})
