#!/usr/bin/env bash
# Builds and runs the benchmarks (release, single-threaded). Extra arguments go to Google Benchmark,
# e.g. bench/run.sh --benchmark_filter=bunny
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build/release/bench/toonfem_bench --benchmark_min_time=0.5 "$@"
build/release/bench/toonfem_bench_collision
