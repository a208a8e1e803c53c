#!/usr/bin/env bash
# BENCHMARKS.md's "Fuzzing" section: builds the libFuzzer targets (make fuzz-build: clang, ASan,
# UBSan in FUZZ_BUILD, default build-fuzz), runs each for FUZZ_SECONDS (default 60) with
# scripts/fuzz.sh and prints its table. Findings fail the run (the table says which).
# Usage: bench/fuzz.sh   (from the project root; bench/run.sh calls it with BENCH_FUZZ=1 or
#        BENCH_SECTIONS=fuzz)
set -uo pipefail
FUZZ_BUILD=${FUZZ_BUILD:-build-fuzz}
SECS=${FUZZ_SECONDS:-60}
make --no-print-directory fuzz-build FUZZ_BUILD="$FUZZ_BUILD" >&2 || exit 1
bash scripts/fuzz.sh "$FUZZ_BUILD" "$SECS" >&2
status=$?
echo "## Fuzzing (make fuzz)"
echo
echo "Command: \`make fuzz FUZZ_SECONDS=$SECS\` (one process per target, clang $(clang --version | head -1 | grep -o '[0-9][0-9.]*' | head -1), ASan + UBSan, -O1; $(date -u '+%Y-%m-%d'))."
echo "Each target starts from its seeds and the corpus earlier runs grew in $FUZZ_BUILD/fuzz/corpus/. What fuzzing"
echo "found, and how each finding was fixed, is listed in tests/fuzz/README.md (\"Findings\"); every reproducer is"
echo "replayed by the suite (\`fuzz_replay.*\`)."
echo
tail -n +3 "$FUZZ_BUILD/fuzz-report.md"
exit $status
