#!/usr/bin/env bash
# Fit and render benchmarks (issues 4 and 5), printed as Markdown on stdout; bench/run.sh puts
# them into BENCHMARKS.md. Usage: bench/fit_render.sh BUILD_DIR WORK_DIR
#   BENCH_FIT_LARGE=0 skips the 100-view convergence run (the issue's time target) and the
#   render tables that use its 16k-kernel model.
set -euo pipefail
NAME=fit_render
# shellcheck source=bench/common.sh
source "$(dirname "$0")/common.sh" "$@"

# Small set: the demo's (40 views, 128x128) for the per-iteration timings.
if [ ! -f "$WORK/small/samples/index.json" ]; then
  log "small data set"
  "$SMOE" capture still-life --rig sphere --inward --count 40 --holdout 8 --res 128x128 --spp 16 --out "$WORK/small/ds" >/dev/null 2>&1
  "$SMOE" proxy still-life --ratio 0.05 --out "$WORK/small/proxy.glb" >/dev/null
  "$SMOE" preprocess "$WORK/small/ds" --proxy "$WORK/small/proxy.glb" --out "$WORK/small/samples" >/dev/null
fi
NS=$(json "$WORK/small/samples/index.json" "sum(d['stats']['samples_per_object'])")

echo "## EM iteration time (smoe fit)"
echo
echo "Data: still-life, 40 views of 128x128 ($NS samples), default microbatch (512 per block). Time per iteration ="
echo "(time after iteration 3 - time after iteration 1) / 2 from the fit log, i.e. E-step, statistics, M-step and the"
echo "validation pass. $THREADS threads, $DATE."
echo "Command: \`smoe fit SAMPLES --kernels K --max-iters 3 --patience 100 [--exact-e-step] --out MODEL.smoe\`"
echo
echo "| kernels | truncated E-step | exact E-step | exact / truncated |"
echo "|---|---|---|---|"
for K in 1024 4096 16384 65536; do
  row="| $K |"
  declare -A t=()
  for mode in trunc exact; do
    flag=""
    [ "$mode" = exact ] && flag="--exact-e-step"
    if [ "$mode" = exact ] && [ "$K" -gt 16384 ] && [ "${BENCH_EXACT_64K:-0}" != 1 ]; then
      t[$mode]=""
      continue
    fi
    log "EM K=$K $mode"
    "$SMOE" fit "$WORK/small/samples" --kernels "$K" --max-iters 3 --patience 100 $flag --quiet --out "$WORK/em.smoe" >/dev/null
    t[$mode]=$(json "$WORK/em.smoe.fit.json" "'%.3f' % ((d['iterations'][2]['seconds'] - d['iterations'][0]['seconds']) / 2)")
  done
  if [ -n "${t[exact]}" ]; then
    ratio=$(python3 -c "print('%.1fx' % (${t[exact]} / ${t[trunc]}))")
    echo "$row ${t[trunc]} s | ${t[exact]} s | $ratio |"
  else
    echo "$row ${t[trunc]} s | not run (BENCH_EXACT_64K=1 runs it; > 1 min per iteration) | |"
  fi
  unset t
done
echo
echo "The number of fitted kernels can be below K: an object gets at most samples / 8 kernels."
echo

[ "${BENCH_FIT_LARGE:-1}" = 1 ] || exit 0

# Large set: the issue's target case (default scene, 100 training views, 256x256, 16k kernels).
L="$WORK/large"
if [ ! -f "$L/samples/index.json" ]; then
  log "large data set (110 views of 256x256)"
  "$SMOE" capture still-life --rig sphere --inward --count 100 --holdout 10 --res 256x256 --spp 16 --out "$L/ds" >/dev/null 2>&1
  "$SMOE" proxy still-life --ratio 0.05 --out "$L/proxy.glb" >/dev/null
  "$SMOE" preprocess "$L/ds" --proxy "$L/proxy.glb" --out "$L/samples" >/dev/null
fi
NL=$(json "$L/samples/index.json" "sum(d['stats']['samples_per_object'])")
echo "## Convergence: validation PSNR against kernels and time"
echo
echo "Data: still-life, 100 training views of 256x256 (+10 held out), proxy at 5 % of the faces, $NL samples."
echo "Default parameters (stop when validation PSNR gains < 0.02 dB over 10 iterations), seed 0, $THREADS threads, $DATE."
echo "Command: \`/usr/bin/time -v smoe fit SAMPLES --kernels K --out MODEL.smoe\`. Target (issue 4): 16k kernels"
echo "converged in under 10 minutes."
echo
echo "| kernels | iterations | stop | validation PSNR | wall time | s / iteration | peak RSS | model bytes | under 10 min |"
echo "|---|---|---|---|---|---|---|---|---|"
: > "$WORK/psnr_time.dat"
for K in 1024 4096 16384; do
  log "fit K=$K"
  /usr/bin/time -v "$SMOE" fit "$L/samples" --kernels "$K" --quiet --out "$L/m$K.smoe" > "$WORK/fit$K.out" 2> "$WORK/fit$K.time"
  rss=$(awk -F: '/Maximum resident/ {printf "%.0f MiB", $2 / 1024}' "$WORK/fit$K.time")
  bytes=$(stat -c %s "$L/m$K.smoe")
  python3 - "$L/m$K.smoe.fit.json" "$K" "$rss" "$bytes" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1])); K, rss, size = sys.argv[2], sys.argv[3], sys.argv[4]
it = d['iterations']; s = d['seconds']
print(f"| {d['kernels']} | {len(it)} | {d['stop']} | {it[-1]['validation_psnr']:.2f} dB | {s:.1f} s | "
      f"{s / max(1, len(it)):.2f} s | {rss} | {size} | {'yes' if s < 600 else 'no'} |")
EOF
  json "$L/m$K.smoe.fit.json" "'\n'.join('%d %.3f %.3f' % ($K, i['seconds'], i['validation_psnr']) for i in d['iterations'])" >> "$WORK/psnr_time.dat"
  echo >> "$WORK/psnr_time.dat"; echo >> "$WORK/psnr_time.dat"
done
echo
if command -v gnuplot >/dev/null; then
  mkdir -p docs/images
  gnuplot <<EOF
set terminal pngcairo size 640,400 font ",10" noenhanced
set output "docs/images/bench-psnr-time.png"
set title "smoe fit: validation PSNR against wall time (still-life, 100 views 256x256, $THREADS threads)"
set xlabel "seconds"; set ylabel "validation PSNR (dB)"; set key bottom right; set grid
plot "$WORK/psnr_time.dat" index 0 using 2:3 with lines lw 2 title "1024 kernels", \
     "" index 1 using 2:3 with lines lw 2 title "4096 kernels", \
     "" index 2 using 2:3 with lines lw 2 title "16384 kernels"
EOF
  echo "![validation PSNR against time](docs/images/bench-psnr-time.png)"
  echo
else
  echo "(gnuplot is not installed: no plot; \`apt-get install gnuplot-nox\` adds it.)"
  echo
fi

# Render speed with the 16k model.
M="$L/m16384.smoe"
echo "## Render speed (smoe render)"
echo
echo "Model: the 16k-kernel model above ($(json "$L/m16384.smoe.fit.json" "d['kernels']") kernels). Frame time = ray cast + shade"
echo "from timing.json (loading, BVH building and writing excluded), mean over the views; $THREADS threads, $DATE."
echo "Single-camera rows of raycast and bvh are the median of 5 renders of that camera (\`--repeat 5\`)."
echo "Every mode renders the same camera (\`--eye 1.2,1.0,1.6 --look-at 0,0,0 --fov 40\`) at both resolutions; the"
echo "last rows are bvh over the 10 held-out views (\`--split test --res 512x512\`). \`raycast\` is \`--raycast-only\`:"
echo "the Embree floor (same ray casting, no shading). \"experts skipped\": the share of the kernel-pixel pairs counted in"
echo "kernels / pixel whose gate weight was computed but was negligible at all 16 pixels of a block, so that their"
echo "expert was not (\`experts_skipped\` of timing.json; bvh only). \`none\` is the classic global SMoE: it computes"
echo "every kernel's expert at every pixel, and so does \`object\` (the exact reference)."
echo
echo "| resolution | mode | frame time | ray cast | shade | kernels / pixel | experts skipped | vs none | vs raycast |"
echo "|---|---|---|---|---|---|---|---|---|"
render_row() {  # res label args...
  local res=$1 label=$2; shift 2
  log "render $res $label"
  "$SMOE" render "$M" --proxy "$L/proxy.glb" "$@" --out "$WORK/r" >/dev/null 2>&1
  json "$WORK/r/timing.json" "'%.2f %.2f %.2f %.1f %.0f' % (d['mean']['total_ms'], d['mean']['raycast_ms'], d['mean']['shade_ms'], d['mean']['kernels_per_pixel'], 100 * sum(v['experts_skipped'] for v in d['views']) / len(d['views']))"
}
declare -A bvh_ms=() bvh_vsray=() bvh_kpp=()
for res in 512x512 1920x1080; do
  cams=(--eye 1.2,1.0,1.6 --look-at 0,0,0 --fov 40 --res $res)
  declare -A r=()
  # The fast modes render the camera 5 times and keep the median frame (--repeat 5); object and
  # none take a second or more per frame, where one frame is steady enough.
  r[raycast]=$(render_row $res raycast "${cams[@]}" --raycast-only --repeat 5)
  r[bvh]=$(render_row $res bvh "${cams[@]}" --cull bvh --repeat 5)
  r[bvh_nolamb]=$(render_row $res bvh_nolamb "${cams[@]}" --cull bvh --no-lambertian --repeat 5)
  r[object]=$(render_row $res object "${cams[@]}" --cull object)
  # none evaluates every kernel at every pixel: timed at 512x512 only (minutes per frame at 1080p).
  r[none]=""
  [ "$res" = 512x512 ] && r[none]=$(render_row $res none "${cams[@]}" --cull none)
  for mode in raycast bvh bvh_nolamb object none; do
    [ -n "${r[$mode]}" ] || continue
    read -r tot ray sh kpp skip <<< "${r[$mode]}"
    vsnone=""; vsray=""
    if [ -n "${r[none]}" ]; then read -r ntot _ <<< "${r[none]}"; vsnone=$(python3 -c "print('%.0fx faster' % ($ntot / $tot))"); fi
    read -r rtot _ <<< "${r[raycast]}"; vsray=$(python3 -c "print('%.1fx' % ($tot / $rtot))")
    label=$mode; [ $mode = bvh_nolamb ] && label="bvh, --no-lambertian"
    skip="$skip %"; [[ $mode == bvh* ]] || skip=""
    echo "| $res | $label | $tot ms | $ray ms | $sh ms | $kpp | $skip | $vsnone | $vsray |"
    [ $mode = bvh ] && bvh_ms[$res]=$tot && bvh_vsray[$res]=$vsray && bvh_kpp[$res]=$kpp
  done
  unset r
done
read -r tot ray sh kpp skip <<< "$(render_row 512x512 views --dataset "$L/ds" --split test --res 512x512 --cull bvh)"
echo "| 512x512, 10 held-out views | bvh | $tot ms | $ray ms | $sh ms | $kpp | $skip % | | |"
echo
# The table's "vs none" divides two renders minutes apart, and this shared machine's speed
# drifts by up to 25 % between minutes: the 100x target is also measured paired, bvh and none
# right after each other, 3 rounds, median of the per-round ratios.
ratios=()
for i in 1 2 3; do
  cams=(--eye 1.2,1.0,1.6 --look-at 0,0,0 --fov 40 --res 512x512)
  read -r b _ <<< "$(render_row 512x512 "paired bvh $i" "${cams[@]}" --cull bvh --repeat 5)"
  read -r n _ <<< "$(render_row 512x512 "paired none $i" "${cams[@]}" --cull none)"
  ratios+=("$(python3 -c "print('%.1f' % ($n / $b))")")
done
med=$(python3 -c "import statistics, sys; print('%.1f' % statistics.median(map(float, sys.argv[1:])))" "${ratios[@]}")
echo "Paired (512x512, same camera; bvh \`--repeat 5\` then none, 3 rounds): none / bvh = ${ratios[*]}; median ${med}x."
echo
echo "Targets (issue 5): bvh >= 100x faster than none; 512x512 < 50 ms; 1920x1080 < 250 ms; bvh <= 2x the ray cast."
verdict() { python3 -c "import sys; print('met' if eval(sys.argv[1]) else 'missed')" "$1"; }
echo "Here: ${med}x paired ($(verdict "$med >= 100")); ${bvh_ms[512x512]} ms ($(verdict "${bvh_ms[512x512]} < 50"));"
echo "${bvh_ms[1920x1080]} ms ($(verdict "${bvh_ms[1920x1080]} < 250")); ${bvh_vsray[512x512]} and ${bvh_vsray[1920x1080]} the ray cast"
echo "($(verdict "${bvh_vsray[512x512]%x} <= 2 and ${bvh_vsray[1920x1080]%x} <= 2")). The last goal needs the shading of"
echo "${bvh_kpp[512x512]} (512x512) and ${bvh_kpp[1920x1080]} (1080p) kernels per pixel to cost no more than one Embree ray: each"
echo "kernel-pixel pair costs a 6-D Mahalanobis distance, an exp and a 3x6 expert, and the culling (BVH traversal,"
echo "bounds) adds a fixed cost per 16x16 tile."
echo
