find_package(GTest REQUIRED)
include(GoogleTest)
set(toonfem_test_sources
  math/test_rotation.cpp
  math/test_storage.cpp
  math/test_updatable_cholesky.cpp
  parallel/test_executor.cpp
  mesh/test_tet_mesh.cpp
  fem/test_tet_kernels.cpp
  fem/test_element_lanes.cpp
  solve/test_solvers.cpp
  solve/test_node_cholesky.cpp
  solve/test_convergence.cpp
  world/test_dynamics.cpp
  world/test_cantilever.cpp
  world/test_energy_monitor.cpp
  world/test_fast_impacts.cpp
  world/test_sleep.cpp
  world/test_step_input.cpp
  io/test_mesh_io.cpp
  io/test_output_folder.cpp
  scene/test_scene.cpp
  control/test_deformation_control.cpp
  control/test_stretch.cpp
  control/test_squash.cpp
  control/test_squash_energy.cpp
  control/test_drag.cpp
  control/test_principles.cpp
  solve/test_inversion.cpp
  scene/test_frame_times.cpp
  collide/test_sphere_tree.cpp
  collide/test_obstacles.cpp
  collide/test_body_contact.cpp
  collide/test_contact_solver.cpp
)
# The sanitize preset builds and runs a subset (docs/robustness.md says which, and why).
set(TOONFEM_TEST_SUBSET "" CACHE STRING "test files of toonfem_tests to build, as a list of paths below tests/ (empty: all)")
if(TOONFEM_TEST_SUBSET)
  set(toonfem_test_sources ${TOONFEM_TEST_SUBSET})
endif()
add_executable(toonfem_tests test_main.cpp ${toonfem_test_sources})
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(toonfem_tests PRIVATE toonfem::core toonfem::io GTest::gtest nlohmann_json::nlohmann_json)
target_include_directories(toonfem_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(toonfem_tests PRIVATE
  TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TOONFEM_BINARY_DIR="${PROJECT_BINARY_DIR}")
if(TOONFEM_HAVE_GMSH AND NOT TOONFEM_TEST_SUBSET)
  target_sources(toonfem_tests PRIVATE mesher/test_tetrahedralize.cpp)
  target_link_libraries(toonfem_tests PRIVATE toonfem::mesher)
endif()
# The tests read internal headers (src/): their inline kernels are built as the library's are, or
# one symbol would exist in two instruction sets and the linker would keep either.
target_compile_options(toonfem_tests PRIVATE ${TOONFEM_WARNINGS} ${TOONFEM_ARCH_FLAGS})
gtest_discover_tests(toonfem_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# Heap allocations per step (its own binary: it interposes malloc; not with the sanitizers, which do too).
if(NOT TOONFEM_SANITIZE AND NOT TOONFEM_TEST_SUBSET)
  add_executable(toonfem_allocation_tests test_main.cpp world/test_allocation.cpp)
  target_link_libraries(toonfem_allocation_tests PRIVATE toonfem::core GTest::gtest)
  target_include_directories(toonfem_allocation_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(toonfem_allocation_tests PRIVATE TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TOONFEM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_compile_options(toonfem_allocation_tests PRIVATE ${TOONFEM_WARNINGS} ${TOONFEM_ARCH_FLAGS})
  gtest_discover_tests(toonfem_allocation_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

# The command line, end to end: exit codes and outputs.
if(TOONFEM_BUILD_APPS)
  find_package(nlohmann_json 3 REQUIRED)
  add_executable(toonfem_cli_tests test_main.cpp cli/test_cli.cpp)
  target_link_libraries(toonfem_cli_tests PRIVATE GTest::gtest nlohmann_json::nlohmann_json)
  target_compile_definitions(toonfem_cli_tests PRIVATE TOONFEM_EXE="$<TARGET_FILE:toonfem>"
    TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TOONFEM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_dependencies(toonfem_cli_tests toonfem)
  gtest_discover_tests(toonfem_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

# The README's library example.
add_executable(toonfem_hello_world ${PROJECT_SOURCE_DIR}/examples/hello_world.cpp)
target_link_libraries(toonfem_hello_world PRIVATE toonfem::core)
add_test(NAME example.hello_world COMMAND toonfem_hello_world)

# The renderer, the render surfaces and the exports.
if(TOONFEM_BUILD_RENDER)
  find_package(TinyGLTF REQUIRED)
  add_executable(toonfem_render_tests test_main.cpp render/test_render.cpp render/test_style.cpp)
  target_link_libraries(toonfem_render_tests PRIVATE toonfem::core toonfem::io toonfem::render GTest::gtest)
  target_include_directories(toonfem_render_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(toonfem_render_tests PRIVATE TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TINYGLTF_IMPLEMENTATION TINYGLTF_NO_STB_IMAGE
    TINYGLTF_NO_STB_IMAGE_WRITE TINYGLTF_NO_EXTERNAL_IMAGE)
  target_compile_options(toonfem_render_tests PRIVATE ${TOONFEM_WARNINGS})
  gtest_discover_tests(toonfem_render_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

# find_package(toonfem) from an install: a consumer of toonfem::core alone needs Eigen alone.
# (Not in the sanitize build: its libraries need the sanitizer runtimes a plain consumer lacks.)
if(NOT TOONFEM_SANITIZE)
  add_test(NAME install.core_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh
           ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(install.core_consumer PROPERTIES TIMEOUT 600)
endif()

# Python (pytest through CTest): the bindings, and the exports as their consumers read them
# (VTK 9's readers, the Khronos glTF validator, Blender headless with the add-on).
if(TARGET toonfem_python)
  set(TOONFEM_PYTEST_ENV "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "TOONFEM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  set(pytests python/test_bindings.py)
  if(TOONFEM_BUILD_APPS)
    list(APPEND TOONFEM_PYTEST_ENV "TOONFEM_EXE=$<TARGET_FILE:toonfem>")
    list(APPEND pytests python/test_drop_vs_cli.py python/test_vtk_export.py python/test_gltf_validator.py
         blender/test_blender_addon.py)
  endif()
  foreach(file IN LISTS pytests)
    get_filename_component(dir ${file} DIRECTORY)
    get_filename_component(name ${file} NAME_WE)
    string(REPLACE "test_" "" name ${name})
    add_test(NAME ${dir}.${name} COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
             ${CMAKE_CURRENT_SOURCE_DIR}/${file})
    set_tests_properties(${dir}.${name} PROPERTIES ENVIRONMENT "${TOONFEM_PYTEST_ENV}" TIMEOUT 900)
  endforeach()
endif()

# Fuzz targets: replayed on their seeds and regression inputs in every build; fuzzed in the sanitize preset.
add_subdirectory(fuzz)
