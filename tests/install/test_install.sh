#!/usr/bin/env bash
# Installs the build into a temporary prefix and builds a consumer of toonfem::core only, with
# nlohmann-json, assimp, OpenGL, PNG and pkg-config made unfindable: the core needs Eigen alone.
# Also: render headers are installed exactly when the render library is.
#   test_install.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1 source=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
lib=$(ls -d "$tmp"/prefix/lib*/ | head -1)
if [ -f "$lib/libtoonfem_render.a" ] || [ -f "$lib/libtoonfem_render.so" ]; then
  [ -f "$tmp/prefix/include/toonfem/render/renderer.hpp" ] || { echo "render library installed without its headers"; exit 1; }
else
  [ ! -d "$tmp/prefix/include/toonfem/render" ] || { echo "render headers installed without the library"; exit 1; }
fi
[ ! -d "$tmp/prefix/include/toonfem/mesher" ] || { echo "the GPL mesher's headers are installed"; exit 1; }
cmake -S "$source/tests/install/consumer" -B "$tmp/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$tmp/prefix" -DTOONFEM_EXAMPLE="$source/examples/hello_world.cpp" \
  -DCMAKE_DISABLE_FIND_PACKAGE_nlohmann_json=ON -DCMAKE_DISABLE_FIND_PACKAGE_assimp=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenGL=ON -DCMAKE_DISABLE_FIND_PACKAGE_PNG=ON -DCMAKE_DISABLE_FIND_PACKAGE_PkgConfig=ON >/dev/null
cmake --build "$tmp/consumer" >/dev/null
"$tmp/consumer/consumer"
# Without components and with every dependency findable, io (and render) come along as before.
cmake -S "$source/tests/install/consumer" -B "$tmp/consumer_all" -G Ninja -DCMAKE_PREFIX_PATH="$tmp/prefix" \
  -DTOONFEM_EXAMPLE="$source/examples/hello_world.cpp" -DEXPECT_IO=ON >/dev/null
# The installed command line finds its plugins in <libdir>/toonfem: it renders and meshes.
if [ -x "$tmp/prefix/bin/toonfem" ]; then
  exe="$tmp/prefix/bin/toonfem"
  ls "$tmp"/prefix/lib*/toonfem/libtoonfem_render_plugin.so >/dev/null || { echo "the render plugin is not installed"; exit 1; }
  "$exe" run "$source/scenes/drop.json" --duration 0.05 --frames -q --out "$tmp/run" ||
    { echo "the installed toonfem cannot render"; exit 1; }
  [ -f "$tmp/run/frames/frame_00000.png" ] || { echo "the installed toonfem wrote no frame"; exit 1; }
  if ls "$tmp"/prefix/lib*/toonfem/libtoonfem_mesher_plugin.so >/dev/null 2>&1; then
    printf 'OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n' >"$tmp/tet.off"
    "$exe" mesh "$tmp/tet.off" -o "$tmp/tet.msh" --tets 100 >/dev/null || { echo "the installed toonfem cannot mesh"; exit 1; }
  fi
fi
echo "install: toonfem::core consumer built and ran against $tmp/prefix"
