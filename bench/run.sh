#!/usr/bin/env bash
# Builds and runs the benchmarks (release). Extra arguments go to Google Benchmark,
# e.g. bench/run.sh --benchmark_filter=bunny. docs/benchmarks.md shows a run and explains the tables.
#   TOONFEM_FASTCOROT_DIR=DIR  the FastCorotatedFEM peer's folder (default ../shared/peers/fastcorot)
#   TOONFEM_BENCH_ONLY=core    only the solver-core tables (the peer, statics, the first step)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
peer_src=${TOONFEM_FASTCOROT_DIR:-$(pwd)/../shared/peers/fastcorot}
peer=""
if [ -x "$peer_src/build.sh" ]; then
  peer_out=$(pwd)/build/release/bench/fastcorot
  [ -x "$peer_out/bench_fastcorot" ] || "$peer_src/build.sh" "$peer_out" >/dev/null
  peer=$peer_out/bench_fastcorot
else
  echo "bench: no FastCorotatedFEM at $peer_src (set TOONFEM_FASTCOROT_DIR): its comparison is skipped"
fi
if [ "${TOONFEM_BENCH_ONLY:-}" != core ]; then
  build/release/bench/toonfem_bench --benchmark_min_time=0.5 "$@"
  build/release/bench/toonfem_bench_collision
  bench/pile_memory.sh 1000
fi
build/release/bench/toonfem_bench_solver_core $peer
