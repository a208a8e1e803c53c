#!/usr/bin/env bash
# The pipeline on the default built-in scene, as far as it is built:
# scene -> rig -> capture -> proxy -> preprocess -> fit -> SMoE renders of the held-out views
# -> eval (PSNR, SSIM, contact sheet), the ULR baseline, and point-viewer renders of the samples.
# Usage: scripts/demo.sh SMOE_BINARY OUT_DIR
set -euo pipefail
SMOE=${1:-build/smoe}
OUT=${2:-demo}
mkdir -p "$OUT"
SCENE=$("$SMOE" scene list | head -n 1 | cut -f 1)
echo "== demo on built-in scene '$SCENE' -> $OUT"
"$SMOE" scene export "$SCENE" "$OUT/$SCENE.glb"
"$SMOE" info "$OUT/$SCENE.glb"
"$SMOE" rig sphere --scene "$OUT/$SCENE.glb" --inward --count 40 --holdout 8 --res 128x128 --out "$OUT/rig.json"
"$SMOE" capture "$OUT/$SCENE.glb" --rig "$OUT/rig.json" --spp 16 --out "$OUT/dataset"
"$SMOE" info "$OUT/dataset"
"$SMOE" proxy "$OUT/$SCENE.glb" --ratio 0.05 --out "$OUT/proxy.glb"
"$SMOE" preprocess "$OUT/dataset" --proxy "$OUT/proxy.glb" --out "$OUT/samples"
"$SMOE" render "$OUT/samples" --method points --dataset "$OUT/dataset" --split test --out "$OUT/points"
"$SMOE" fit "$OUT/samples" --kernels 4096 --max-iters 60 --out "$OUT/model.smoe"
"$SMOE" info "$OUT/model.smoe" | head -n 4
"$SMOE" render "$OUT/model.smoe" --proxy "$OUT/proxy.glb" --dataset "$OUT/dataset" --split test --out "$OUT/renders"
"$SMOE" eval "$OUT/renders" --dataset "$OUT/dataset" --split test --out "$OUT/eval"
"$SMOE" render --method ulr --proxy "$OUT/proxy.glb" --dataset "$OUT/dataset" --split test --out "$OUT/ulr"
"$SMOE" eval "$OUT/ulr" --dataset "$OUT/dataset" --split test --out "$OUT/ulr-eval" | tail -n 1
echo "== demo done: data set in $OUT/dataset, samples in $OUT/samples, model $OUT/model.smoe,"
echo "   SMoE renders of the held-out views in $OUT/renders, PSNR/SSIM and the contact sheet in $OUT/eval,"
echo "   the ULR baseline in $OUT/ulr ($OUT/ulr-eval), point-viewer renders in $OUT/points"
echo "   (smoe demo with the comparison table and the HTML report is not built yet)"
