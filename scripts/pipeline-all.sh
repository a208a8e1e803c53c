#!/usr/bin/env bash
# Runs capture -> proxy -> preprocess -> fit -> render on every built-in scene and every shared
# real glTF model (issue 4 and 5 "done when"), small enough to finish in minutes, and checks per
# scene: the fit reports a validation PSNR; the same seed gives the same MODEL.smoe bytes with 1
# and 2 threads; every held-out view renders with --cull bvh and differs from --cull object by at
# most 1 in any 8-bit channel (idiff); and it prints the held-out PSNR of the SMoE renders.
#
# Usage: scripts/pipeline-all.sh [SMOE_BINARY] [OUT_DIR]
# Environment: ASSETS (../shared/assets), RES (96x96), VIEWS (32), HOLDOUT (4), SPP (4),
#   KERNELS (1024), ITERS (60).
set -euo pipefail
SMOE=${1:-build/smoe}
OUT=${2:-}
ASSETS=${ASSETS:-../shared/assets}
RES=${RES:-96x96}
VIEWS=${VIEWS:-32}
HOLDOUT=${HOLDOUT:-4}
SPP=${SPP:-4}
KERNELS=${KERNELS:-1024}
ITERS=${ITERS:-60}
if [ -z "$OUT" ]; then
  OUT=$(mktemp -d)
  trap 'rm -rf "$OUT"' EXIT
fi
mkdir -p "$OUT"
[ -x "$SMOE" ] || { echo "pipeline-all: no smoe binary at '$SMOE'" >&2; exit 2; }
command -v idiff >/dev/null || { echo "pipeline-all: idiff (openimageio-tools) is missing" >&2; exit 2; }

scenes=()
while IFS=$'\t' read -r name _; do scenes+=("$name"); done < <("$SMOE" scene list)
if [ -d "$ASSETS" ]; then
  while IFS= read -r f; do scenes+=("$f"); done < <(find "$ASSETS" -maxdepth 2 \( -name '*.glb' -o -name '*.gltf' \) | sort)
fi

printf '%-28s %8s %8s %10s %8s %12s %10s %s\n' scene kernels "val dB" "fit s" "same" "bvh=object" "test dB" "render ms"
failed=0
for s in "${scenes[@]}"; do
  name=$(basename "$s")
  name=${name%.*}
  d="$OUT/$name"
  mkdir -p "$d"
  if ! { "$SMOE" capture "$s" --rig sphere --inward --count "$VIEWS" --holdout "$HOLDOUT" --res "$RES" --spp "$SPP" --out "$d/ds" &&
         "$SMOE" proxy "$s" --ratio 0.25 --out "$d/proxy.glb" &&
         "$SMOE" preprocess "$d/ds" --proxy "$d/proxy.glb" --out "$d/samples" &&
         "$SMOE" fit "$d/samples" --kernels "$KERNELS" --max-iters "$ITERS" --threads 2 --out "$d/m.smoe" &&
         "$SMOE" fit "$d/samples" --kernels "$KERNELS" --max-iters "$ITERS" --threads 1 --quiet --out "$d/m1.smoe" &&
         "$SMOE" render "$d/m.smoe" --proxy "$d/proxy.glb" --dataset "$d/ds" --split test --out "$d/bvh" &&
         "$SMOE" render "$d/m.smoe" --proxy "$d/proxy.glb" --dataset "$d/ds" --split test --cull object --out "$d/object"; } \
      > "$d/log" 2>&1; then
    echo "FAIL  $name: $(tail -n 1 "$d/log")"
    failed=$((failed + 1))
    continue
  fi
  summary=$(grep '^fit:' "$d/log" | tail -n 1)
  kernels=$(sed 's/fit: \([0-9]*\) kernels.*/\1/' <<<"$summary")
  val=$(sed 's/.*validation PSNR \([0-9.]*\) dB.*/\1/' <<<"$summary")
  secs=$(sed 's/.*dB, \([0-9.]*\) s/\1/' <<<"$summary")
  same=no
  cmp -s "$d/m.smoe" "$d/m1.smoe" && same=yes
  equal=yes
  sum=0
  n=0
  for f in "$d/bvh"/*.png; do
    b=$(basename "$f")
    # -fail 0.0041: any channel off by more than 1/255 fails.
    idiff -fail 0.0041 -failpercent 0 "$f" "$d/object/$b" >/dev/null 2>&1 || equal=no
    p=$(idiff -a "$d/ds/images/$b" "$f" 2>&1 | sed -n 's/.*Peak SNR = \([0-9.inf]*\).*/\1/p') || true
    [ -n "$p" ] && [ "$p" != inf ] && sum=$(awk -v a="$sum" -v b="$p" 'BEGIN { print a + b }') && n=$((n + 1))
  done
  test_db=$(awk -v a="$sum" -v n="$n" 'BEGIN { if (n) printf "%.2f", a / n; else print "-" }')
  ms=$(python3 -c "import json; print('%.1f' % json.load(open('$d/bvh/timing.json'))['mean']['total_ms'])")
  printf '%-28s %8s %8s %10s %8s %12s %10s %s\n' "$name" "$kernels" "$val" "$secs" "$same" "$equal" "$test_db" "$ms"
  [ "$same" = yes ] && [ "$equal" = yes ] || failed=$((failed + 1))
done
echo "pipeline-all: $((${#scenes[@]} - failed)) of ${#scenes[@]} scenes passed (test dB: mean PSNR of the held-out SMoE renders against the captures)"
[ "$failed" -eq 0 ]
