find_package(benchmark REQUIRED)
if(NOT TOONFEM_HAVE_GMSH)
  message(WARNING "benchmarks need gmsh (they tetrahedralise the bunny); skipped")
  return()
endif()

# The Bullet peer, once per precision, as dlopen-able modules (they cannot share one process
# otherwise: both define the same symbols).
find_path(BULLET_INCLUDE_DIR btBulletDynamicsCommon.h PATH_SUFFIXES bullet)
foreach(precision f64 f32)
  if(precision STREQUAL "f64")
    set(suffix "-float64")
  else()
    set(suffix "")
  endif()
  set(libs "")
  foreach(component BulletSoftBody BulletDynamics BulletCollision LinearMath)
    find_library(BULLET_${component}_${precision} NAMES ${component}${suffix})
    list(APPEND libs ${BULLET_${component}_${precision}})
  endforeach()
  add_library(toonfem_bullet_${precision} MODULE bullet_peer.cpp)
  target_include_directories(toonfem_bullet_${precision} PRIVATE ${BULLET_INCLUDE_DIR})
  target_link_libraries(toonfem_bullet_${precision} PRIVATE ${libs})
  target_compile_options(toonfem_bullet_${precision} PRIVATE -w)
  if(precision STREQUAL "f64")
    target_compile_definitions(toonfem_bullet_${precision} PRIVATE BT_USE_DOUBLE_PRECISION)
  endif()
  set_target_properties(toonfem_bullet_${precision} PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()

add_executable(toonfem_bench bench_step.cpp)
target_link_libraries(toonfem_bench PRIVATE toonfem::core toonfem::io toonfem::mesher benchmark::benchmark ${CMAKE_DL_LIBS})
target_compile_definitions(toonfem_bench PRIVATE TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TOONFEM_BENCH_DIR="${CMAKE_CURRENT_BINARY_DIR}")
add_dependencies(toonfem_bench toonfem_bullet_f64 toonfem_bullet_f32)

add_executable(toonfem_bench_collision bench_collision.cpp)
target_link_libraries(toonfem_bench_collision PRIVATE toonfem::core toonfem::io toonfem::mesher)
target_compile_definitions(toonfem_bench_collision PRIVATE TOONFEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The solver core against FastCorotatedFEM (run by bench/run.sh, which builds the peer) and against
# converged references: docs/benchmarks.md.
add_executable(toonfem_bench_solver_core bench_solver_core.cpp)
target_link_libraries(toonfem_bench_solver_core PRIVATE toonfem::core toonfem::io)
