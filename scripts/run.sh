#!/usr/bin/env bash
# Set up (packages, build) and run the default scene (the bouncing ball of the paper's Figure 1,
# rendered to out/fig1/fig1.mp4 and out/fig1/timelapse.png), or the scene given.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/release/apps/toonfem run "${1:-scenes/fig1.json}" "${@:2}"
