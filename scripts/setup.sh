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
  libeigen3-dev            # toonfem::core
  libsuitesparse-dev libmetis-dev  # toonfem::core: CHOLMOD sparse factorisations (supernodal, METIS ordering)
  libopenblas0-serial      # a fast BLAS/LAPACK for CHOLMOD's supernodes (one thread: the solvers run their own)
  nlohmann-json3-dev       # scene files, stats.json
  libcli11-dev             # command line
  libassimp-dev            # surface import (OBJ/PLY/STL/OFF/glTF)
  libgmsh-dev gmsh         # tetrahedralisation (tool layer only: GPL)
  libgtest-dev libgmock-dev
  libbenchmark-dev
  time                     # bench/pile_memory.sh: resident memory (/usr/bin/time -v)
  libbullet-dev            # the benchmark peer
  # toonfem::render: OpenGL through EGL (Mesa's software rasteriser where there is no GPU), PNG, MP4
  libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
  libpng-dev libavcodec-dev libavformat-dev libavutil-dev libswscale-dev
  libtinygltf-dev          # reads the glTF exports back in the tests
  # the viewer: a window (GLFW), panels (Dear ImGui); Xvfb runs it without a display in the tests
  libglfw3-dev libimgui-dev xvfb xauth
  # the Python module (pybind11, for Debian's python3) and its tests
  pybind11-dev python3-dev python3-numpy python3-pytest
  python3-vtk9             # reads the VTK exports back in the tests (ParaView's readers)
  blender                  # the Blender add-on's tests, headless (Debian's 3.4)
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

# The Khronos glTF validator (the tests check every example scene's glb with it), project-local.
if [ ! -f third_party/gltf-validator/node_modules/gltf-validator/package.json ]; then
  mkdir -p third_party/gltf-validator
  (cd third_party/gltf-validator && npm install --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 >/dev/null) ||
    echo "setup: could not install gltf-validator from npm; the glTF validation test will be skipped"
fi

preset="${TOONFEM_PRESET:-release}"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"

# `python3 -c "import toonfem"`: a toonfem.pth naming this build's python/ folder, in the
# site-packages of Debian's python3 and of the python3 on PATH when that is another interpreter
# of the same version (the module loads only in the version it was built for).
module_dir="$PWD/build/$preset/python"
if [ -d "$module_dir/toonfem" ]; then
  built=$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  for py in /usr/bin/python3 "$(command -v python3 || true)"; do
    [ -x "$py" ] || continue
    [ "$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" = "$built" ] || continue
    site=$("$py" -c 'import site; print(site.getsitepackages()[0])')
    mkdir -p "$site" && echo "$module_dir" > "$site/toonfem.pth"
  done
fi
