#!/usr/bin/env bash
# Set up (packages, build) and run the default scene, or the scene given.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/release/apps/toonfem run "${1:-scenes/drop.json}" "${@:2}"
