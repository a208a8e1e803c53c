#!/usr/bin/env bash
# Proxy robustness (issue 6, item 4): how SMoE and ULR degrade as the proxy gets coarser, noisier
# or is replaced by boxes. One data set; for every proxy: preprocess, fit, render SMoE and ULR, eval.
# Prints a Markdown section on stdout (bench/run.sh puts it into BENCHMARKS.md) and writes
# docs/images/proxy-robustness.png when gnuplot is installed.
# Usage: bench/proxy.sh BUILD_DIR WORK_DIR     (about 4 minutes on the 2-core machine)
set -euo pipefail
NAME=proxy
# shellcheck source=bench/common.sh
source "$(dirname "$0")/common.sh" "$@"
SCENE=${PROXY_SCENE:-still-life}
K=${PROXY_KERNELS:-4096}

DS="$WORK/ds"
if [ ! -f "$DS/transforms.json" ]; then
  log "data set"
  "$SMOE" capture "$SCENE" --rig sphere --inward --count 60 --holdout 8 --res 160x160 --spp 16 --out "$DS" >/dev/null 2>&1
fi
# The oracle does not depend on the proxy: one reference line.
"$SMOE" render --method ulr --geometry depth --dataset "$DS" --split test --out "$WORK/ulr-oracle" >/dev/null
"$SMOE" eval "$WORK/ulr-oracle" --dataset "$DS" --out "$WORK/ulr-oracle.eval" >/dev/null
ORACLE=$(mean_psnr "$WORK/ulr-oracle.eval")

echo "## Proxy robustness (SMoE and ULR against the proxy)"
echo
echo "Data: $SCENE, 60 training and 8 held-out views of 160x160 (\`smoe capture $SCENE --rig sphere --inward --count 60"
echo "--holdout 8 --res 160x160\`). For each proxy: \`smoe proxy $SCENE PROXY_FLAGS --out P.glb\`, \`smoe preprocess DATASET"
echo "--proxy P.glb\`, \`smoe fit SAMPLES --kernels $K --max-iters 100\`, \`smoe render MODEL --proxy P.glb\` and"
echo "\`smoe render --method ulr --proxy P.glb\` of the held-out views, \`smoe eval\`. Noise is Gaussian vertex"
echo "displacement along the normal with sigma as a fraction of the scene diagonal, at decimation ratio 0.05 (seed 0)."
echo "Hausdorff distance: \`smoe info P.glb --original SCENE\`, as a fraction of the scene diagonal. PSNR fg = over the"
echo "ground truth's object pixels. Reference: ULR with the depth oracle (no proxy) scores $(echo "$ORACLE" | cut -d' ' -f1) dB"
echo "($(echo "$ORACLE" | cut -d' ' -f2) dB fg). $THREADS threads, $DATE."
echo
echo "| proxy | flags | faces | Hausdorff / diagonal | SMoE PSNR | SMoE PSNR fg | ULR PSNR | ULR PSNR fg | SMoE - ULR (fg) |"
echo "|---|---|---|---|---|---|---|---|---|"
: > "$WORK/proxy.dat"
i=0
"$SMOE" scene export "$SCENE" "$WORK/scene.glb" >/dev/null
while IFS='|' read -r name flags; do
  log "$name"
  P="$WORK/p$i"
  mkdir -p "$P"
  # shellcheck disable=SC2086
  "$SMOE" proxy "$WORK/scene.glb" $flags --out "$P/proxy.glb" > "$P/proxy.log"
  faces=$(awk '$1 == "total" { print $4 }' "$P/proxy.log")
  haus=$("$SMOE" info "$P/proxy.glb" --original "$WORK/scene.glb" | sed -n 's/.*max over.*(\([0-9.]*\) % of the diagonal).*/\1 %/p')
  "$SMOE" preprocess "$DS" --proxy "$P/proxy.glb" --out "$P/samples" >/dev/null
  "$SMOE" fit "$P/samples" --kernels "$K" --max-iters 100 --quiet --out "$P/model.smoe" >/dev/null
  "$SMOE" render "$P/model.smoe" --proxy "$P/proxy.glb" --dataset "$DS" --split test --out "$P/smoe" >/dev/null
  "$SMOE" render --method ulr --proxy "$P/proxy.glb" --dataset "$DS" --split test --out "$P/ulr" >/dev/null
  "$SMOE" eval "$P/smoe" --dataset "$DS" --out "$P/smoe.eval" >/dev/null
  "$SMOE" eval "$P/ulr" --dataset "$DS" --out "$P/ulr.eval" >/dev/null
  read -r sp spf <<< "$(mean_psnr "$P/smoe.eval")"
  read -r up upf <<< "$(mean_psnr "$P/ulr.eval")"
  diff=$(python3 -c "print('%+.2f' % ($spf - $upf))")
  echo "| $name | \`${flags}\` | $faces | ${haus:--} | $sp | $spf | $up | $upf | $diff |"
  echo "$i \"$name\" $sp $spf $up $upf" >> "$WORK/proxy.dat"
  rm -rf "$P/samples"
  i=$((i + 1))
done <<'LIST'
original (ratio 1)|--ratio 1
ratio 0.25|--ratio 0.25
ratio 0.05|--ratio 0.05
ratio 0.01|--ratio 0.01
noise 0.5 %|--ratio 0.05 --noise 0.005
noise 1 %|--ratio 0.05 --noise 0.01
noise 2 %|--ratio 0.05 --noise 0.02
boxes|--boxes
LIST
echo
if command -v gnuplot >/dev/null; then
  mkdir -p docs/images
  oracle_fg=$(echo "$ORACLE" | cut -d' ' -f2)
  gnuplot <<GP
set terminal pngcairo size 720,400 font ",10" noenhanced
set output "docs/images/proxy-robustness.png"
set title "Proxy robustness: foreground PSNR of held-out views ($SCENE, $K kernels)"
set ylabel "PSNR fg (dB)"; set grid ytics; set key bottom left
set xtics rotate by -25; set xrange [-0.5:$((i - 1)).5]
plot "$WORK/proxy.dat" using 1:4:xtic(2) with linespoints lw 2 pt 7 title "SMoE", \
     "" using 1:6 with linespoints lw 2 pt 5 title "ULR", \
     $oracle_fg with lines dt 2 lc rgb "#777777" title "ULR, depth oracle (no proxy)"
GP
  echo "![foreground PSNR against the proxy](docs/images/proxy-robustness.png)"
  echo
else
  echo "(gnuplot is not installed: no plot; \`apt-get install gnuplot-nox\` adds it.)"
  echo
fi
