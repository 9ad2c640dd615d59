#!/usr/bin/env bash
# Runs one libFuzzer target for a bounded time: the CTest test fuzz.<target> of the sanitize preset
# (docs/robustness.md). The working corpus (first folder) starts from the seed folders; an input
# that crashes, leaks, runs out of memory or hangs is written to tests/fuzz/regressions/<target>/,
# where the replay test of every build runs it from then on (commit it with the fix).
#
#   scripts/fuzz_one.sh FUZZER NAME SECONDS CORPUS_DIR REGRESSIONS_DIR SEED_DIR...
set -uo pipefail
exe=$1 name=$2 seconds=$3 corpus=$4 regressions=$5
shift 5
mkdir -p "$corpus" "$regressions"
log="$corpus.log"
export LSAN_OPTIONS="suppressions=$(cd "$(dirname "$0")/.." && pwd)/tests/fuzz/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
"$exe" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
  -artifact_prefix="$regressions/" "$corpus" "$@" >"$log" 2>&1
status=$?
stat() { grep -o "stat::$1: *[0-9]*" "$log" | grep -o '[0-9]*$' | tail -1; }
done_line=$(grep -E '^#[0-9]+[[:space:]]+DONE' "$log" | tail -1)
corpus_size=$(echo "$done_line" | grep -o 'corp: [0-9]*/[0-9]*[a-zA-Z]*' | cut -d' ' -f2)
line="fuzz $name: ${seconds} s, $(stat number_of_executed_units) runs, $(stat average_exec_per_sec) exec/s, corpus ${corpus_size:-?} (inputs/bytes), $(echo "$done_line" | grep -o 'cov: [0-9]*')"
echo "$line"
echo "$line" >>"$(dirname "$corpus")/summary.txt"
if [ $status -ne 0 ]; then
  echo "fuzz $name FAILED (exit $status); the input is in $regressions/:"
  tail -60 "$log"
  exit 1
fi
