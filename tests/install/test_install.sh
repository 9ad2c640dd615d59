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
echo "install: toonfem::core consumer built and ran against $tmp/prefix"
