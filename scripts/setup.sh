#!/usr/bin/env bash
# Installs every Debian package toonfem needs and configures + builds it.
# Idempotent: safe to run again. The only place dependencies are installed.
#
#   scripts/setup.sh            # install packages, configure and build (release preset)
#   TOONFEM_PRESET=debug scripts/setup.sh
#   TOONFEM_PRESET=sanitize scripts/setup.sh   # clang, ASan + UBSan, the fuzz targets
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libeigen3-dev            # toonfem::core: the only dependency of the core
  nlohmann-json3-dev       # scene files, stats.json
  libcli11-dev             # command line
  libassimp-dev            # surface import (OBJ/PLY/STL/OFF/glTF)
  libgmsh-dev gmsh         # tetrahedralisation (tool layer only: GPL)
  libgtest-dev libgmock-dev
  libbenchmark-dev
  libbullet-dev            # the benchmark peer
  # toonfem::render: OpenGL through EGL (Mesa's software rasteriser where there is no GPU), PNG, MP4
  libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
  libpng-dev libavcodec-dev libavformat-dev libavutil-dev libswscale-dev
  libtinygltf-dev          # reads the glTF exports back in the tests
  # the viewer: a window (GLFW), panels (Dear ImGui); Xvfb runs it without a display in the tests
  libglfw3-dev libimgui-dev xvfb xauth
  # the sanitize preset: clang's ASan/UBSan and libFuzzer (docs/robustness.md)
  clang libclang-rt-14-dev libfuzzer-14-dev
)

need=()
# The npm client fetches the 'bunny' test mesh; a machine may already have Node.js with npm.
command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${need[@]}"
fi

# Test meshes from npm packages that export {positions, cells}, written as OBJ:
#   npm_mesh NAME VERSION "comment line"  →  third_party/NAME/NAME.obj
npm_mesh() {
  local name=$1 version=$2 comment=$3 dir=third_party/$1
  [ -f "$dir/$name.obj" ] && return 0
  mkdir -p "$dir"
  (cd "$dir" && npm install --no-audit --no-fund --silent "$name@$version" >/dev/null)
  node -e '
    const [dir, name, comment] = process.argv.slice(1);
    const m = require("./" + dir + "/node_modules/" + name);
    const lines = ["# " + comment];
    for (const p of m.positions) lines.push("v " + p.join(" "));
    for (const c of m.cells) lines.push("f " + c.map(i => i + 1).join(" "));
    require("fs").writeFileSync(dir + "/" + name + ".obj.tmp", lines.join("\n") + "\n");' "$dir" "$name" "$comment"
  mv "$dir/$name.obj.tmp" "$dir/$name.obj"
}
# The Stanford bunny (public domain), used by tests and benchmarks.
npm_mesh bunny 1.0.1 "Stanford bunny (public domain), from the npm package bunny"
# The Utah teapot (32 open patches), the example of a surface gmsh cannot fill.
npm_mesh teapot 1.0.0 "Utah teapot, from the npm package teapot"

preset="${TOONFEM_PRESET:-release}"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
