# Fuzz targets (docs/robustness.md). Every build replays each target's seeds and the regression
# inputs through it (tests fuzz_replay.<target>); with TOONFEM_BUILD_FUZZERS (clang, the sanitize
# preset) each target is also a libFuzzer binary, run for TOONFEM_FUZZ_SECONDS by a test fuzz.<target>.
set(TOONFEM_FUZZ_SECONDS 20 CACHE STRING "how long each fuzz.<target> test fuzzes, s")
set(fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

# name, source, seed folders (beside tests/fuzz/seeds/<name>)
function(toonfem_fuzz_target name source)
  set(seeds ${fuzz_dir}/seeds/${name} ${ARGN})
  set(regressions ${fuzz_dir}/regressions/${name})
  add_executable(toonfem_fuzz_${name}_replay replay_main.cpp ${source})
  target_link_libraries(toonfem_fuzz_${name}_replay PRIVATE toonfem::core toonfem::io)
  add_test(NAME fuzz_replay.${name} COMMAND toonfem_fuzz_${name}_replay ${seeds} ${regressions})
  if(TOONFEM_BUILD_FUZZERS)
    add_executable(toonfem_fuzz_${name} ${source})
    target_link_libraries(toonfem_fuzz_${name} PRIVATE toonfem::core toonfem::io)
    target_link_options(toonfem_fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_test(NAME fuzz.${name}
             COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz_one.sh $<TARGET_FILE:toonfem_fuzz_${name}> ${name}
                     ${TOONFEM_FUZZ_SECONDS} ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name} ${regressions} ${seeds})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 600)
  endif()
endfunction()

toonfem_fuzz_target(scene fuzz_scene.cpp ${PROJECT_SOURCE_DIR}/scenes)
toonfem_fuzz_target(tetgen fuzz_tetgen.cpp)
toonfem_fuzz_target(msh22 fuzz_msh.cpp)
toonfem_fuzz_target(msh41 fuzz_msh.cpp ${PROJECT_SOURCE_DIR}/scenes/meshes)
toonfem_fuzz_target(vtk fuzz_vtk.cpp)
toonfem_fuzz_target(surface fuzz_surface.cpp)
foreach(t msh22 msh41)
  string(REGEX REPLACE "msh(.)(.)" "\\1.\\2" version ${t})
  foreach(exe toonfem_fuzz_${t}_replay toonfem_fuzz_${t})
    if(TARGET ${exe})
      target_compile_definitions(${exe} PRIVATE TOONFEM_MSH_VERSION="${version}")
    endif()
  endforeach()
endforeach()
