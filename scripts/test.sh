#!/usr/bin/env bash
# Set up (packages, build) and run the whole test suite through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
ctest --preset "${TOONFEM_PRESET:-release}" -j "$(nproc)"
