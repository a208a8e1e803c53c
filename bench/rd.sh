#!/usr/bin/env bash
# Rate-distortion (issue 6, item 3): `smoe demo` on the default scene with several kernel budgets,
# printed as a Markdown section on stdout (bench/run.sh puts it into BENCHMARKS.md); copies the
# plot and the 16k model's contact sheet into docs/images/.
# Usage: bench/rd.sh BUILD_DIR WORK_DIR     (about 6 minutes on the 2-core machine)
set -euo pipefail
NAME=rd
# shellcheck source=bench/common.sh
source "$(dirname "$0")/common.sh" "$@"
KERNELS=${RD_KERNELS:-256,1024,4096,16384}
ARGS="--views 100 --holdout 10 --res 256x256 --kernels $KERNELS --max-iters 200"
log "smoe demo $ARGS"
# shellcheck disable=SC2086
"$SMOE" demo $ARGS --out "$WORK/rd" > "$WORK/rd.log" 2>&1 || { tail -n 20 "$WORK/rd.log" >&2; exit 1; }
echo "## Rate-distortion and baselines (held-out views)"
echo
echo "Command: \`smoe demo $ARGS --out DIR\` ($THREADS threads, $DATE): still-life, 100 training and 10 held-out"
echo "views of 256x256 at 16 spp, proxy at 5 % of the faces, one SMoE model per kernel budget (default fit parameters"
echo "except at most 200 EM iterations), and the baselines from the same training views, proxy and cameras. Size: the"
echo "model file's bytes for SMoE, the training PNGs for ULR and nearest, the SAMPLES block files for points; the proxy"
echo "($(stat -c %s "$WORK/rd/proxy.glb") bytes) comes on top of every method but the depth oracle and points."
echo "bits per training pixel = 8 x bytes / $(python3 -c "import json; print(json.load(open('$WORK/rd/eval/comparison.json'))['rows'][0]['size']['training_pixels'])") training pixels."
echo "\`ulr (depth oracle)\` takes geometry and visibility from the data set's depth maps instead of the proxy: it shows"
echo "what the approximate proxy costs ULR, and is not a method a real capture could run."
echo
cat "$WORK/rd/eval/comparison.md"
echo
mkdir -p docs/images
cp "$WORK/rd/eval/rd.svg" docs/images/rd.svg
largest=${KERNELS##*,}
cp "$WORK/rd/eval/smoe-$largest/contact-sheet.png" docs/images/contact-sheet-smoe.png
echo "![PSNR against bits per training pixel](docs/images/rd.svg)"
echo
