#!/usr/bin/env bash
# BENCHMARKS.md's "COLMAP" section (issue 23): solves ethiopian_head's images_8 with COLMAP
# (scripts/colmap-capture.sh, with the masks), compares its poses with the data set's LLFF poses
# after a similarity alignment (smoe info --poses-against), then runs the pipeline on the COLMAP
# model as on the LLFF one (proxy from the masks, preprocess, fit 16000 kernels, render the 9
# held-out views, ULR and nearest view from the same views and proxy, eval with the masks).
# Needs Debian's colmap (apt-get install colmap) and SMOE_DATASETS (default ../shared/datasets).
# Usage: bench/colmap.sh [BUILD [WORK_DIR]]
set -euo pipefail
NAME=colmap
source "$(dirname "$0")/common.sh" "$@"
DATASETS=${SMOE_DATASETS:-../shared/datasets}
H="$DATASETS/ethiopian_head"
[ -f "$H/poses_bounds.npy" ] || { log "no $H"; exit 1; }
command -v colmap >/dev/null || { log "colmap is not installed (apt-get install colmap)"; exit 1; }
C="$WORK/colmap"
rm -rf "$C" "$WORK/r" "$WORK/cmp"
log "COLMAP on $H/images_8"
bash scripts/colmap-capture.sh "$H/images_8" "$C" --threads "$THREADS" --masks "$H/masks_8" >"$WORK/colmap.log" 2>&1
poses=$("$SMOE" info "$H" --poses-against "$C" | sed "s|$C|OUT|g; s|$H|\$H|g")
log "pipeline on the COLMAP model"
"$SMOE" proxy --from-masks "$C" --out "$WORK/proxy.glb" >"$WORK/proxy.log" 2>&1
"$SMOE" preprocess "$C" --proxy "$WORK/proxy.glb" --out "$WORK/samples" >"$WORK/preprocess.log" 2>&1
"$SMOE" fit "$WORK/samples" --kernels 16000 --quiet --out "$WORK/m16000.smoe" >"$WORK/fit.log" 2>&1
"$SMOE" render "$WORK/m16000.smoe" --proxy "$WORK/proxy.glb" --dataset "$C" --split test --out "$WORK/r/smoe-16000" >/dev/null 2>&1
for m in ulr nearest; do
  "$SMOE" render --method "$m" --proxy "$WORK/proxy.glb" --dataset "$C" --split test --out "$WORK/r/$m" >/dev/null 2>&1
done
"$SMOE" eval "$WORK/r/smoe-16000" "$WORK/r/ulr" "$WORK/r/nearest" --dataset "$C" --split test --out "$WORK/cmp" >/dev/null 2>&1

echo "## COLMAP: poses and the pipeline on a structure-from-motion model (issue 23)"
echo
echo "Command: \`bash bench/colmap.sh\` ($DATE, $THREADS threads, $(colmap -h 2>/dev/null | grep -o 'COLMAP [0-9.]*' | head -1)):"
echo "\`scripts/colmap-capture.sh \$H/images_8 OUT --masks \$H/masks_8\` (H = ethiopian_head; SIMPLE_PINHOLE, one camera, why"
echo "in the script), then \`smoe info \$H --poses-against OUT\`:"
echo
echo '```'
grep "^colmap-capture: " "$WORK/colmap.log" | sed "s|^colmap-capture: ||; s|$C|OUT|g; s|$H|\$H|g" || true
echo "$poses"
echo '```'
echo
echo "The pipeline on that model, as on the LLFF poses in \"Fidelity and rate\" (proxy: \`smoe proxy --from-masks\` of the"
echo "COLMAP data set; every 8th view held out, the same 9 views; foreground = the masks):"
echo
echo "| renders | method | size | bits per training pixel | PSNR (dB) | PSNR fg (dB) | SSIM | ms per frame |"
echo "|---|---|---|---|---|---|---|---|"
python3 - "$WORK/cmp/comparison.json" <<'PY'
import json, sys
for r in json.load(open(sys.argv[1]))["rows"]:
    z = r.get("size", {})
    method = r["method"] + (" (%d kernels)" % r["kernels"] if r.get("kernels") else "")
    print("| %s | %s | %d kB %s | %.3f | %.2f | %.2f | %.4f | %.1f |" % (r["label"], method, round(z["bytes"] / 1000), z["what"],
          z["bits_per_pixel"], r["psnr"], r.get("psnr_fg", float("nan")), r["ssim"], r.get("frame_ms", 0)))
PY
