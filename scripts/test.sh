#!/usr/bin/env bash
# Set up (packages, build) and run the whole test suite through CTest: the release build's tests,
# then the sanitize preset (clang, ASan + UBSan): the core, collision, scene and I/O tests under the
# sanitizers and each libFuzzer target for TOONFEM_FUZZ_SECONDS (docs/robustness.md).
#   TOONFEM_SANITIZE_RUN=0 bash scripts/test.sh   # the release tests only (a quick local run)
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS
scripts/setup.sh
ctest --preset "${TOONFEM_PRESET:-release}" -j "$(nproc)"
echo "test.sh: set-up, build and tests of ${TOONFEM_PRESET:-release} took $((SECONDS - start)) s"
if [ "${TOONFEM_SANITIZE_RUN:-1}" != 0 ]; then
  phase=$SECONDS
  TOONFEM_PRESET=sanitize scripts/setup.sh
  if [ -n "${TOONFEM_FUZZ_SECONDS:-}" ]; then cmake -S . --preset sanitize -DTOONFEM_FUZZ_SECONDS="$TOONFEM_FUZZ_SECONDS" >/dev/null; fi
  echo "test.sh: the sanitize build took $((SECONDS - phase)) s"
  phase=$SECONDS
  rm -f build/sanitize/tests/fuzz/corpus/summary.txt
  ctest --preset sanitize -j "$(nproc)"
  echo "test.sh: sanitizer tests and fuzzing took $((SECONDS - phase)) s; the fuzzers:"
  cat build/sanitize/tests/fuzz/corpus/summary.txt
fi
echo "test.sh: everything took $((SECONDS - start)) s"
