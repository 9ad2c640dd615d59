# The toonfem command line and its plugins (toonfem/plugins.hpp). The executable links toonfem::core
# and toonfem::io only; gmsh, the renderer (OpenGL/EGL, libpng, libav*) and the viewer (GLFW, Dear
# ImGui) are shared-object plugins it loads on first use, so `toonfem run --no-render` of a scene of
# primitives maps none of them.
find_package(CLI11 REQUIRED)
add_executable(toonfem toonfem/main.cpp toonfem/commands.cpp toonfem/plugins.cpp)
target_link_libraries(toonfem PRIVATE toonfem::core toonfem::io CLI11::CLI11 ${CMAKE_DL_LIBS})
target_include_directories(toonfem PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(toonfem PRIVATE ${TOONFEM_WARNINGS})
# The plugins' calls into toonfem::core and toonfem::io bind to the executable's copies (one
# interrupt flag: a SIGINT stops a video being encoded in the render plugin).
set_target_properties(toonfem PROPERTIES ENABLE_EXPORTS ON)
# Where an installed toonfem finds its plugins, relative to its own folder.
set(TOONFEM_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/toonfem)
file(RELATIVE_PATH TOONFEM_PLUGIN_RELDIR ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}
     ${CMAKE_INSTALL_PREFIX}/${TOONFEM_PLUGIN_INSTALL_DIR})
set(TOONFEM_APP_DEFINITIONS TOONFEM_VERSION="${PROJECT_VERSION}" TOONFEM_PLUGIN_RELDIR="${TOONFEM_PLUGIN_RELDIR}")
target_compile_definitions(toonfem PRIVATE ${TOONFEM_APP_DEFINITIONS})
install(TARGETS toonfem RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Static libraries linked into a shared object must be position independent.
set_target_properties(toonfem_core toonfem_io PROPERTIES POSITION_INDEPENDENT_CODE ON)

# toonfem_plugin(NAME SOURCES... LIBRARIES ...): lib<NAME>.so beside the executable (the build
# tree) and in <libdir>/toonfem (installed); building toonfem builds it.
function(toonfem_plugin name)
  cmake_parse_arguments(PARSE_ARGV 1 P "" "" "SOURCES;LIBRARIES")
  add_library(${name} MODULE ${P_SOURCES})
  target_link_libraries(${name} PRIVATE toonfem::core toonfem::io ${P_LIBRARIES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/toonfem)
  target_compile_options(${name} PRIVATE ${TOONFEM_WARNINGS})
  target_compile_definitions(${name} PRIVATE ${TOONFEM_APP_DEFINITIONS})
  set_target_properties(${name} PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  install(TARGETS ${name} LIBRARY DESTINATION ${TOONFEM_PLUGIN_INSTALL_DIR})
  add_dependencies(toonfem ${name})
endfunction()

if(TOONFEM_HAVE_GMSH)
  # The one binary of the tool that links libgmsh (GPL).
  set_target_properties(toonfem_mesher PROPERTIES POSITION_INDEPENDENT_CODE ON)
  toonfem_plugin(toonfem_mesher_plugin SOURCES toonfem/mesher_plugin.cpp LIBRARIES toonfem::mesher)
endif()

if(TOONFEM_BUILD_RENDER)
  set_target_properties(toonfem_render PROPERTIES POSITION_INDEPENDENT_CODE ON)
  toonfem_plugin(toonfem_render_plugin SOURCES toonfem/render_plugin.cpp LIBRARIES toonfem::render)

  find_package(glfw3 REQUIRED)
  find_library(IMGUI_LIBRARY imgui REQUIRED)
  find_library(STB_LIBRARY stb REQUIRED)  # Dear ImGui's font rasteriser (Debian builds imgui against libstb)
  find_path(IMGUI_INCLUDE_DIR imgui/imgui.h REQUIRED)
  toonfem_plugin(toonfem_viewer_plugin SOURCES toonfem/viewer.cpp
                 LIBRARIES toonfem::render ${IMGUI_LIBRARY} ${STB_LIBRARY} glfw OpenGL::OpenGL)
  target_include_directories(toonfem_viewer_plugin PRIVATE ${IMGUI_INCLUDE_DIR}/imgui ${IMGUI_INCLUDE_DIR})
endif()
