#!/usr/bin/env bash
# Runs every libFuzzer target of a SMOE_FUZZ build for a bounded time each (`make fuzz`;
# tests/fuzz/README.md). Each target starts from its committed seeds (tests/fuzz/corpus/<t>/)
# and the corpus earlier runs grew (BUILD/fuzz/corpus/<t>/); findings (crash, sanitizer report,
# leak, timeout, out of memory) land in BUILD/fuzz/findings/<t>/. Writes BUILD/fuzz-report.md and
# exits non-zero when any target found something.
# Usage: scripts/fuzz.sh BUILD_DIR [SECONDS_PER_TARGET] [TARGET...]
set -uo pipefail
BUILD=${1:?usage: $0 BUILD_DIR [SECONDS] [TARGET...]}
SECONDS_EACH=${2:-60}
shift $(( $# >= 2 ? 2 : 1 ))
ROOT=$(cd "$(dirname "$0")/.." && pwd)
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for f in "$ROOT"/tests/fuzz/*_fuzz.cpp; do b=$(basename "$f" _fuzz.cpp); targets+=("$b"); done
fi
report="$BUILD/fuzz-report.md"
{
  echo "# make fuzz: $(date -u '+%Y-%m-%d %H:%M UTC'), ${SECONDS_EACH} s per target, $(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo '?')"
  echo
  echo "| target | executions | exec/s | coverage (edges) | corpus | peak RSS (MB) | result |"
  echo "|---|---:|---:|---:|---:|---:|---|"
} >"$report"
failed=0
for t in "${targets[@]}"; do
  exe="$BUILD/fuzz_$t"
  [ -x "$exe" ] || { echo "fuzz: $exe is not built (make fuzz builds it)" >&2; exit 2; }
  work="$BUILD/fuzz/corpus/$t" found="$BUILD/fuzz/findings/$t" log="$BUILD/fuzz/$t.log"
  mkdir -p "$work" "$found"
  echo "fuzz: $t for ${SECONDS_EACH} s ..."
  # Leaks count; -timeout: an input that takes over 10 s is a hang; -rss_limit_mb: runaway memory.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    "$exe" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$found/" "$work" "$ROOT/tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rss=$(grep -o 'stat::peak_rss_mb: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*')
  corp=$(grep -o 'corp: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*')
  if [ $rc -eq 0 ]; then
    result=clean
  else
    failed=1
    art=$(ls -t "$found" 2>/dev/null | head -1)
    what=$(grep -m1 -oE 'ERROR: [A-Za-z]+: [^ ]+|smoe fuzz finding: .*|ERROR: libFuzzer: [a-z-]+|runtime error: .*' "$log" | head -1)
    result="FINDING: ${what:-exit $rc} (${art:-no artifact}; $log)"
    echo "fuzz: $t: $result" >&2
  fi
  echo "| $t | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${corp:-?} | ${rss:-?} | $result |" >>"$report"
done
echo
cat "$report"
[ $failed -eq 0 ] || { echo "fuzz: findings above; reproduce with $BUILD/fuzz_TARGET FILE" >&2; exit 1; }
