#!/usr/bin/env bash
# Writes BENCHMARKS.md: every stage's table with machine, threads, date and the command.
# Usage: bench/run.sh [BUILD_DIR]   (from the project root; `make bench` calls it)
# Environment:
#   BENCH_LARGE=1 (default) also runs preprocessing benchmark (b), 676 views of 512x512 (about
#                 4 minutes on the 2-core machine, 2 GB of temporary disk); BENCH_LARGE=0 skips it.
#   BENCH_FIT_LARGE=0, BENCH_RD=0, BENCH_PROXY=0 skip the fit convergence / render tables
#                 (bench/fit_render.sh), the rate-distortion table (bench/rd.sh, ~6 min) and the
#                 proxy sweep (bench/proxy.sh, ~4 min).
#   BENCH_FIDELITY=0 skips the fidelity tables (bench/fidelity.sh, ~20 min: mixer_cycles and smoe's
#                 own captures, SMoE at four budgets against ULR on PNG and JPEG-coded views).
#   BENCH_FUZZ=1  also runs the fuzz targets (bench/fuzz.sh: a clang build and ~11 min); else a
#                 "Fuzzing" section already in BENCHMARKS.md is kept as it is.
#   BENCH_SECTIONS="fidelity preprocess partition samples image fit rd proxy fuzz colmap view" (any of them) re-measures only
#                 those sections (fit: bench/fit_render.sh's three) and replaces them in the
#                 existing BENCHMARKS.md.
#   TMPDIR        where the temporary data sets and SAMPLES go (removed at exit).
# Needs GNU time (/usr/bin/time, Debian package `time`, in scripts/install-deps.sh) for the peak
# resident memory of preprocessing.
set -euo pipefail
BUILD=${1:-build}
OUT=BENCHMARKS.md
BENCH_LARGE=${BENCH_LARGE:-1}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
SMOE="$BUILD/smoe"
for exe in "$SMOE" "$BUILD/rig_bench" "$BUILD/partition_bench" "$BUILD/samples_bench" "$BUILD/image_bench"; do
  [ -x "$exe" ] || { echo "bench/run.sh: $exe is missing: build the smoe, rig_bench, partition_bench, samples_bench and image_bench targets first" >&2; exit 1; }
done
[ -x /usr/bin/time ] || { echo "bench/run.sh: /usr/bin/time (GNU time) is missing: run scripts/install-deps.sh" >&2; exit 1; }
DATE=$(date -u +%Y-%m-%d)
# Seconds of GNU time's "Elapsed (wall clock) time (h:mm:ss or m:ss): M:SS.ss" line.
elapsed_seconds() {
  awk -F': ' '/Elapsed \(wall clock\)/ { n = split($NF, t, ":"); s = 0; for (i = 1; i <= n; ++i) s = s * 60 + t[i]; print s }' "$1"
}

# Captures still-life with an inward sphere rig of $1 views at 512x512 into $2 (timed, one line).
capture_set() {
  local views=$1 dir=$2 start end
  start=$(date +%s.%N)
  "$SMOE" capture still-life --rig sphere --inward --count "$views" --res 512x512 --spp 1 --out "$dir" >/dev/null 2>&1
  end=$(date +%s.%N)
  awk -v s="$start" -v e="$end" -v n="$views" 'BEGIN { printf "%.1f s (%.3f s per view)", e - s, (e - s) / n }'
}

# CPU time the hypervisor gave to other guests, all CPUs, in clock ticks since boot (/proc/stat
# "cpu" line, 8th value: steal; 0 on bare metal).
steal_ticks() { awk '/^cpu / { print $9 }' /proc/stat; }

# One preprocessing run under GNU time; prints a table row:
# preprocess_row CASE VIEWS DATASET MEMORY_FLAG BOUND_BYTES
preprocess_row() {
  local name=$1 views=$2 dataset=$3 memory=$4 bound=$5
  local out="$TMP/samples-$views-$memory" log="$TMP/pp-$views-$memory.log" tv="$TMP/time-$views-$memory.txt"
  # Three runs (the machine is shared and noisy); the row is the run of median wall time.
  local r runs=""
  for r in 1 2 3; do
    rm -rf "$out"
    # Each run starts without dirty pages: the capture's and the previous runs' writes would
    # otherwise still be going to disk, and Linux throttles a writer past its dirty limits
    # (a (b) run took 5.7-8.8 s with 129-173 % CPU depending on what was left before it).
    sync
    local steal0 steal1
    steal0=$(steal_ticks)
    /usr/bin/time -v "$SMOE" preprocess "$dataset" --proxy "$TMP/proxy.glb" --memory "$memory" --out "$out" >"$log.$r" 2>"$tv.$r"
    steal1=$(steal_ticks)
    echo $((steal1 - steal0)) >"$tv.$r.steal"
    runs="$runs$(elapsed_seconds "$tv.$r") $r"$'\n'
  done
  r=$(printf "%s" "$runs" | sort -n | sed -n 2p | cut -d' ' -f2)
  cp "$log.$r" "$log"
  cp "$tv.$r" "$tv"
  local steal
  steal=$(awk -v ticks="$(cat "$tv.$r.steal")" -v t="$(elapsed_seconds "$tv")" -v n="$(nproc)" -v hz="$(getconf CLK_TCK)" \
      'BEGIN { printf "%.0f %%", 100 * ticks / hz / (t * n) }')
  local secs rss_kb cpu samples pixels blocks ooc
  secs=$(elapsed_seconds "$tv")
  cpu=$(awk -F': ' '/Percent of CPU this job got/ { print $NF }' "$tv")
  rss_kb=$(awk -F': ' '/Maximum resident set size/ { print $NF }' "$tv")
  samples=$(sed -n 's/^preprocess: \([0-9]*\) samples in.*/\1/p' "$log")
  blocks=$(sed -n 's/^preprocess: [0-9]* samples in \([0-9]*\) blocks.*/\1/p' "$log")
  pixels=$(sed -n 's/.* from \([0-9]*\) training pixels.*/\1/p' "$log")
  ooc=$(grep -q '"out_of_core": *true' "$out/index.json" && echo "out of core" || echo "in memory")
  local nb
  nb=$(python3 -c "import json, sys; p = json.load(open(sys.argv[1]))['params']; print('%d (%d)' % (p['buckets'], p['buckets_split']))" "$out/index.json")
  local pad
  pad=$(python3 -c "import json, sys; b = json.load(open(sys.argv[1]))['blocks']; print('%.1f %%' % (100.0 * sum(x['padding'] for x in b) / sum(x['count'] for x in b)))" "$out/index.json")
  awk -v name="$name" -v views="$views" -v mem="$memory" -v ooc="$ooc" -v t="$secs" -v kb="$rss_kb" \
      -v n="$samples" -v px="$pixels" -v blocks="$blocks" -v bound="$bound" -v cpu="$cpu" -v nb="$nb" -v pad="$pad" -v steal="$steal" 'BEGIN {
    rss = kb * 1024; mib = rss / 1048576
    samples_ok = (n / t >= 10e6) ? "yes" : sprintf("no (%.2fx short)", 10e6 / (n / t))
    rss_ok = (rss < bound) ? "yes" : "no"
    printf "| %s | %d | %.1f M | %.2f M | %d | %s | %s | `--memory %s` (%s) | %.2f s | %s | %s | %.2f M/s | %.2f M/s | %s | %.0f MiB | %s |\n",
      name, views, px / 1e6, n / 1e6, blocks, pad, nb, mem, ooc, t, cpu, steal, px / t / 1e6, n / t / 1e6, samples_ok, mib, rss_ok }'
  rm -rf "$out"
}

# Issue 3's preprocessing benchmark: (a) 169 views of 512x512 (44 M pixels, the 2020 thesis's
# largest set) in memory and within 256 MiB; (b) 4x the views within 256 MiB.
preprocess_section() {
  local faces cap169 cap676=""
  faces=$("$SMOE" proxy still-life --ratio 0.05 --out "$TMP/proxy.glb" | awk '$1 == "total" { print $4 }')
  echo "## Preprocessing (reprojection, partition, SAMPLES writing)"
  echo
  echo "Data: built-in scene still-life, inward Fibonacci sphere rig, 512x512 views. Captured with 1 sample per pixel:"
  echo "preprocessing reads the images and never looks at how they were anti-aliased, so a low spp only shortens the set-up."
  echo "Proxy: \`smoe proxy still-life --ratio 0.05 --out PROXY.glb\` ($faces faces). Every training pixel's ray is cast against it;"
  echo "pixels that miss it (the rig sees the table and backdrop edge-on or from behind) are counted but give no sample."
  echo "Each row is the run of median wall time of three (all three write the same bytes); each run starts after \`sync\`, so"
  echo "that no earlier write (the capture's, a previous run's) is still being flushed while it runs."
  echo "Peak RSS is GNU time's maximum resident set size of the whole process; times are the whole process's wall time;"
  echo "CPU use is (user + system time) / wall time (200 % = both cores busy); steal is the share of the run's CPU time (wall"
  echo "time x cores) the hypervisor gave to other guests (/proc/stat), which makes the same code slower. pixels/s counts training pixels reprojected,"
  echo "samples/s the samples written (pixels whose ray hits the proxy)."
  echo "\"In memory\" gives a bound large enough that no sample goes to disk (\`--memory 16G\`; objects are still partitioned in"
  echo "spatial buckets of at most 256k samples). The buckets column is \`buckets\` (\`buckets_split\` of them split again on disk)"
  echo "from the SAMPLES index; padding is the share of stored samples that repeat another of their block (blocks are padded"
  echo "to 4096). $THREADS threads (the default, all cores), $DATE."
  echo "Target (issue 3): at least 10 M samples/s and peak RSS under the \`--memory\` bound."
  echo
  cap169=$(capture_set 169 "$TMP/set169")
  echo "Commands: \`smoe capture still-life --rig sphere --inward --count VIEWS --res 512x512 --spp 1 --out DATASET\`,"
  echo "then \`/usr/bin/time -v smoe preprocess DATASET --proxy PROXY.glb --memory BOUND --out SAMPLES\`."
  echo
  echo "| case | views | training pixels | samples | blocks | padding | buckets (split) | memory | wall time | CPU use | steal | pixels/s | samples/s | >= 10 M samples/s | peak RSS | RSS < bound |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  preprocess_row "(a) in memory" 169 "$TMP/set169" 16G $((16 << 30))
  preprocess_row "(a) 256 MiB" 169 "$TMP/set169" 256M $((256 << 20))
  rm -rf "$TMP/set169"
  if [ "$BENCH_LARGE" = 1 ]; then
    cap676=$(capture_set 676 "$TMP/set676")
    preprocess_row "(b) 256 MiB" 676 "$TMP/set676" 256M $((256 << 20))
    rm -rf "$TMP/set676"
  fi
  echo
  echo "Capture of the inputs (not part of the preprocessing times): 169 views $cap169${cap676:+; 676 views $cap676}."
  # What the process holds before any work: the shared libraries smoe links (OpenImageIO and its
  # dependencies, Embree, TBB) count towards peak RSS but not towards the --memory working set.
  /usr/bin/time -v "$SMOE" --help >/dev/null 2>"$TMP/time-help.txt"
  echo "Process baseline: \`smoe --help\` alone peaks at $(awk -F': ' '/Maximum resident set size/ { printf "%.0f", $NF / 1024 }' "$TMP/time-help.txt") MiB"
  echo "($(ldd "$SMOE" | wc -l) shared libraries mapped); that part of every peak RSS above is outside the \`--memory\` working set."
  [ "$BENCH_LARGE" = 1 ] || echo "Case (b), 676 views, was skipped (BENCH_LARGE=0)."
}

# Median-cut versus octree partition time (bench/partition_bench.cpp) on synthetic surface samples.
partition_section() {
  local args="--benchmark_repetitions=5 --benchmark_report_aggregates_only=true"
  echo "## Partition: median cut versus octree, Google Benchmark"
  echo
  echo "Synthetic surface samples (a unit sphere and a plane, directions in the hemisphere around the normal), 4096 samples per block."
  echo "\`BM_PartitionTree\` times the tree alone; \`BM_PartitionObject\` also pads, shuffles and gathers the blocks; \`BM_PartitionEncoded\` is what"
  echo "preprocessing runs per bucket (3-D median cut over the stored 24-byte records, blocks gathered and checksummed). Medians of 5 repetitions,"
  echo "$THREADS threads, $DATE."
  echo
  echo "Command: \`$BUILD/partition_bench $args\`"
  echo
  echo "| benchmark | partition | space | samples | blocks | median wall time | median CPU time | M samples/s |"
  echo "|---|---|---|---|---|---|---|---|"
  # CSV rows: "name",iterations,real,cpu,unit,bytes/s,items/s,"label",...; split on quotes first
  # (the label holds a comma).
  # shellcheck disable=SC2086
  "$BUILD/partition_bench" $args --benchmark_format=csv 2>/dev/null | awk -F'"' '/_median"/ {
    split($2, part, "/"); split($3, v, ",")
    if (part[2] ~ /^samples:/) { d[2] = 3; split(part[2], n, ":") }  # BM_PartitionEncoded: 3-D only
    else { split(part[3], d, ":"); split(part[4], n, ":") }
    split($4, lab, ", ")
    split(lab[1], kind, " "); blocks = lab[2]; sub(/ blocks/, "", blocks)
    printf "| %s | %s | %sd | %d | %s | %.1f %s | %.1f %s | %.1f |\n", part[1], kind[1] == "median" ? "median cut" : kind[1],
      d[2], n[2], blocks, v[3], v[5], v[4], v[5], v[7] / 1e6 }'
}

# Table rows from a Google Benchmark binary: one per median, ROW a Python expression over the
# benchmark's JSON record b. Usage: gbench_median_rows BINARY "ARGS" ROW
gbench_median_rows() {
  # shellcheck disable=SC2086
  "$1" $2 --benchmark_format=json 2>/dev/null | python3 -c "
import json, sys
for b in json.load(sys.stdin)['benchmarks']:
    if b.get('aggregate_name') == 'median': print($3)"
}

# Sample encoding (bench/samples_bench.cpp): what preprocessing pays per sample for the stored form.
samples_section() {
  local args="--benchmark_repetitions=5 --benchmark_report_aggregates_only=true"
  echo "## Sample encoding (stored 24-byte form), Google Benchmark"
  echo
  echo "64k samples per iteration. \"random\": random unit directions; \"decoded\": directions read back from SAMPLES"
  echo "(lattice directions). BM_EncodeSample encodes one sample per call, BM_EncodeSamples all 64k in one call (the"
  echo "directions side by side in SIMD registers, as preprocessing does; the same bytes). Medians of 5 repetitions, 1 thread, $DATE."
  echo
  echo "Command: \`$BUILD/samples_bench $args\`"
  echo
  echo "| benchmark | directions | median time per sample |"
  echo "|---|---|---|"
  gbench_median_rows "$BUILD/samples_bench" "$args" \
    "'| %s | %s | %.1f ns |' % (b['run_name'].split('/')[0], b.get('label', '') or '-', 1e9 / b['items_per_second'])"
}

# PNG decoding as preprocessing reads its views (bench/image_bench.cpp).
image_section() {
  local args="--benchmark_repetitions=5 --benchmark_report_aggregates_only=true"
  echo "## PNG decoding, Google Benchmark"
  echo
  echo "\`ReadPngRgb8\` (libdeflate's inflate, then the PNG row filters reversed in src/io/png.cpp) of a 512x512 8-bit RGB image"
  echo "(smooth shading with a little noise, written by libpng's adaptive filter choice: mostly Average and Up rows). Medians of 5"
  echo "repetitions, 1 thread, $DATE."
  echo
  echo "Command: \`$BUILD/image_bench $args\`"
  echo
  echo "| benchmark | image | median wall time | M pixels/s |"
  echo "|---|---|---|---|"
  gbench_median_rows "$BUILD/image_bench" "$args" \
    "'| %s | %s | %.2f ms | %.1f |' % (b['run_name'], b.get('label', '-'), b['real_time'], b['items_per_second'] / 1e6)"
}

CPU=$(grep -m1 "model name" /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
THREADS=$(nproc)
# BENCH_SECTIONS="preprocess partition samples fit rd proxy" (any of those) re-measures only those sections
# and replaces them in the existing BENCHMARKS.md (each section from its "## " title to the next).
if [ -n "${BENCH_SECTIONS:-}" ]; then
  [ -f "$OUT" ] || { echo "bench/run.sh: BENCH_SECTIONS needs an existing $OUT" >&2; exit 1; }
  for s in $BENCH_SECTIONS; do
    case "$s" in
      preprocess | partition | samples | image) "${s}_section" >"$TMP/section-$s.md" ;;
      fit) bash bench/fit_render.sh "$BUILD" "$TMP/fit_render" >"$TMP/section-$s.md" ;;
      rd) bash bench/rd.sh "$BUILD" "$TMP/rd" >"$TMP/section-$s.md" ;;
      fidelity) bash bench/fidelity.sh "$BUILD" "$TMP/fidelity" >"$TMP/section-$s.md" ;;
      proxy) bash bench/proxy.sh "$BUILD" "$TMP/proxy" >"$TMP/section-$s.md" ;;
      fuzz) bash bench/fuzz.sh >"$TMP/section-$s.md" ;;
      colmap) bash bench/colmap.sh "$BUILD" "$TMP/colmap" >"$TMP/section-$s.md" ;;
      view) bash bench/view.sh "$BUILD" "$TMP/view" >"$TMP/section-$s.md" ;;
      *) echo "bench/run.sh: unknown section '$s' in BENCH_SECTIONS (fidelity, preprocess, partition, samples, image, fit, rd, proxy, fuzz, colmap, view)" >&2; exit 1 ;;
    esac
  done
  python3 - "$OUT" "$TMP"/section-*.md <<'PY'
import sys
out, sections = sys.argv[1], sys.argv[2:]
def split(text):
    parts, cur = [], []
    for line in text.splitlines(keepends=True):
        if line.startswith("## ") and cur:
            parts.append("".join(cur)); cur = []
        cur.append(line)
    parts.append("".join(cur))
    return parts
parts = split(open(out).read())
for path in sections:
    # A script may print several sections (fit_render.sh does): each replaces its namesake.
    for new in split(open(path).read()):
        new = new.rstrip("\n") + "\n\n"
        title = new.splitlines()[0]
        hits = [i for i, p in enumerate(parts) if p.splitlines()[0] == title]
        if len(hits) > 1:
            sys.exit("bench/run.sh: %s has %d sections titled '%s'" % (out, len(hits), title))
        if hits:
            parts[hits[0]] = new
        else:  # a section new to the file goes at its end
            parts[-1] = parts[-1].rstrip("\n") + "\n\n"
            parts.append(new)
text = "".join(parts).rstrip("\n") + "\n"
open(out + ".tmp", "w").write(text)
PY
  mv "$OUT.tmp" "$OUT"
  echo "replaced the sections ${BENCH_SECTIONS} of $OUT"
  exit 0
fi
{
  echo "# Benchmarks"
  echo
  echo "Generated by \`bench/run.sh\` on $DATE: $CPU, $THREADS threads, $(free -g | awk '/Mem:/{print $2}') GiB."
  echo "The machine is shared and noisy: Google Benchmark figures are medians of repetitions; compare rows of one run as ratios."
  echo
  # Fidelity first: independent data, then smoe's own captures (issue 21).
  [ "${BENCH_FIDELITY:-1}" = 1 ] && bash bench/fidelity.sh "$BUILD" "$TMP/fidelity"
  echo "## Rig creation (poses), Google Benchmark"
  echo
  echo "Command: \`$BUILD/rig_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true\`"
  echo
  echo "| benchmark | median wall time | median CPU time |"
  echo "|---|---|---|"
  "$BUILD/rig_bench" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true --benchmark_format=csv 2>/dev/null \
    | awk -F, '/_median/ {gsub(/"/,"",$1); printf "| %s | %.2f %s | %.2f %s |\n", $1, $3, $5, $4, $5}'
  echo
  echo "## Capture (ground-truth renderer)"
  echo
  "$SMOE" scene export still-life "$TMP/still-life.glb" >/dev/null
  CMD="smoe capture still-life.glb --rig sphere --inward --count 8 --res 256x256 --spp 16 --out DATASET"
  START=$(date +%s.%N)
  "$SMOE" capture "$TMP/still-life.glb" --rig sphere --inward --count 8 --res 256x256 --spp 16 --out "$TMP/ds" >/dev/null 2>&1
  END=$(date +%s.%N)
  echo "Command: \`$CMD\` ($THREADS threads)"
  echo
  echo "| views | resolution | spp | wall time | per view |"
  echo "|---|---|---|---|---|"
  awk -v s="$START" -v e="$END" 'BEGIN { t = e - s; printf "| 8 | 256x256 | 16 | %.2f s | %.3f s |\n", t, t / 8 }'
  echo
  preprocess_section
  echo
  partition_section
  echo
  samples_section
  echo
  image_section
  echo
  echo "## Regression kernels (Google Benchmark)"
  echo
  echo "Command: \`$BUILD/regression_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true\` (1 thread;"
  echo "64 tiles of 64 coherent points on a plane of K kernels; ns_per_eval = time per kernel-point evaluation)."
  echo
  echo "| benchmark | median time | kernels per point | ns per evaluation |"
  echo "|---|---|---|---|"
  "$BUILD/regression_bench" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true --benchmark_format=json 2>/dev/null \
    | python3 -c "
import json, sys
for b in json.load(sys.stdin)['benchmarks']:
    if b.get('aggregate_name') != 'median': continue
    print('| %s | %.2f ms | %.1f | %.2f |' % (b['run_name'], b['real_time'], b['kernels_per_point'], b['ns_per_eval']))"
  echo
  # Fit and render (issues 4 and 5): bench/fit_render.sh prints its own sections.
  bash bench/fit_render.sh "$BUILD" "$TMP/fit_render"
  # Evaluation (issue 6): rate-distortion with the baselines, and the proxy sweep.
  [ "${BENCH_RD:-1}" = 1 ] && bash bench/rd.sh "$BUILD" "$TMP/rd"
  [ "${BENCH_PROXY:-1}" = 1 ] && bash bench/proxy.sh "$BUILD" "$TMP/proxy"
  # Fuzzing (issue 26): measured with BENCH_FUZZ=1, else the section already there is kept.
  if [ "${BENCH_FUZZ:-0}" = 1 ]; then
    echo
    bash bench/fuzz.sh
  elif [ -f "$OUT" ] && grep -q '^## Fuzzing' "$OUT"; then
    echo
    awk '/^## /{keep = ($0 ~ /^## Fuzzing/)} keep' "$OUT"
  fi
  true
} > "$TMP/out.md"
mv "$TMP/out.md" "$OUT"
echo "wrote $OUT"
