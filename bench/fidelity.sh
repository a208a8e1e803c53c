#!/usr/bin/env bash
# Fidelity and rate on independent data and on smoe's own captures (issue 21), as Markdown on
# stdout; bench/run.sh puts it into BENCHMARKS.md (section "fidelity").
# Usage: bench/fidelity.sh BUILD_DIR WORK_DIR
# Environment:
#   SMOE_DATASETS_DIR  the independent data sets (default ../shared/datasets: mixer_cycles)
#   SMOE_ASSETS_DIR    the shared glTF assets (default ../shared/assets: DamagedHelmet,
#                      MetalRoughSpheresNoTextures), captured here with smoe capture
#   FIDELITY_SETS      which sets to run (default "mixer head helmet spheres still-life"; head is
#                      ethiopian_head, a real capture, with a proxy made from its masks)
#   FIDELITY_KERNELS   SMoE kernel budgets (default "2000 4000 8000 16000")
#   FIDELITY_JPEG      JPEG qualities of the ULR rate ladder (default "5 10 20 40 70 90")
#   FIDELITY_IMAGES=1  also copies mixer_cycles' rd.svg and contact sheets into docs/images/
#   FIDELITY_REUSE=1   keeps models and renders already in WORK_DIR (re-evaluates only)
# Per set: SMoE at every budget with `smoe fit`'s defaults (only --kernels chosen), ULR on the
# PNG training images and on JPEG-coded ones, nearest view, ULR with the depth oracle, and (for
# mixer_cycles) the 1 % proxy; every method sees the same training views, proxy and test cameras.
set -euo pipefail
NAME=fidelity
# shellcheck source=bench/common.sh
source "$(dirname "$0")/common.sh" "$@"
DATASETS=${SMOE_DATASETS_DIR:-../shared/datasets}
ASSETS=${SMOE_ASSETS_DIR:-../shared/assets}
SETS=${FIDELITY_SETS:-mixer head helmet spheres still-life}
KERNELS=${FIDELITY_KERNELS:-2000 4000 8000 16000}
JPEG=${FIDELITY_JPEG:-5 10 20 40 70 90}

# The data set and proxy of a set name: "DATASET PROXY" (capturing our own sets first).
prepare() {
  local set=$1 dir="$WORK/$1"
  mkdir -p "$dir"
  case $set in
    mixer)
      [ -f "$DATASETS/mixer_cycles/transforms.json" ] || { log "no $DATASETS/mixer_cycles: skipped"; return 1; }
      echo "$DATASETS/mixer_cycles $DATASETS/mixer_cycles/proxy.glb" ;;
    head)
      [ -f "$DATASETS/ethiopian_head/poses_bounds.npy" ] || { log "no $DATASETS/ethiopian_head: skipped"; return 1; }
      if [ ! -f "$dir/proxy.glb" ]; then
        log "$set: proxy from the masks (visual hull)"
        "$SMOE" proxy --from-masks "$DATASETS/ethiopian_head" --out "$dir/proxy.glb" >"$dir/proxy.log" 2>&1
      fi
      echo "$DATASETS/ethiopian_head $dir/proxy.glb" ;;
    *)
      local scene
      case $set in
        helmet) scene="$ASSETS/DamagedHelmet/DamagedHelmet.glb" ;;
        spheres) scene="$ASSETS/MetalRoughSpheresNoTextures/MetalRoughSpheresNoTextures.glb" ;;
        *) scene=$set ;;
      esac
      if [ "$scene" != "$set" ] && [ ! -f "$scene" ]; then log "no $scene: skipped"; return 1; fi
      if [ ! -f "$dir/ds/transforms.json" ]; then
        log "$set: capture (100 + 12 views of 256x256, 16 spp)"
        "$SMOE" capture "$scene" --rig sphere --inward --count 100 --holdout 12 --res 256x256 --spp 16 --out "$dir/ds" >/dev/null 2>&1
        "$SMOE" proxy "$scene" --ratio 0.1 --out "$dir/proxy.glb" >/dev/null
      fi
      echo "$dir/ds $dir/proxy.glb" ;;
  esac
}

describe() {
  case $1 in
    mixer) echo "mixer_cycles (independent: Blender Cycles, 100 training + 12 test views of 256x256, proxy.glb = 10 % of the faces)" ;;
    head) echo "ethiopian_head (independent, a real capture: 66 photographs at 500x500 (images_8), LLFF poses, every 8th held out (57 + 9); proxy: the visual hull of the training views' masks, \`smoe proxy --from-masks\`; foreground = the masks)" ;;
    helmet) echo "DamagedHelmet (smoe capture: inward sphere, 100 + 12 held-out views of 256x256, 16 spp; proxy --ratio 0.1)" ;;
    spheres) echo "MetalRoughSpheresNoTextures (smoe capture, as above)" ;;
    *) echo "$1 (built-in scene; smoe capture, as above)" ;;
  esac
}

# One SMoE fit + render; prints "fit_seconds validation_psnr".
smoe_row() {
  local dir=$1 samples=$2 proxy=$3 ds=$4 k=$5 tag=$6
  if [ "${FIDELITY_REUSE:-0}" != 1 ] || [ ! -f "$dir/r/smoe-$tag/timing.json" ]; then
    "$SMOE" fit "$samples" --kernels "$k" --quiet --out "$dir/m$tag.smoe" >/dev/null
    "$SMOE" render "$dir/m$tag.smoe" --proxy "$proxy" --dataset "$ds" --split test --out "$dir/r/smoe-$tag" >/dev/null 2>&1
  fi
  echo "$(json "$dir/m$tag.smoe.fit.json" "'%.0f %.2f' % (d['seconds'], d['validation_psnr'])")"
}

echo "## Fidelity and rate (issue 21)"
echo
echo "Every row renders the held-out views of its set (count and size in its heading) with $THREADS threads ($DATE) from the same"
echo "training views, proxy and cameras; PSNR over all pixels and over the ground-truth foreground (PIPELINE.md's protocol; a real"
echo "capture's foreground is its masks, and its all-pixel PSNR compares a flat background with a cluttered room), SSIM on luma,"
echo "size in bytes and bits per training pixel (8 x bytes / training pixels; the proxy is not counted, every method needs it)."
echo "SMoE: \`smoe preprocess DATASET --proxy PROXY\` (held-out views: every 8th), \`smoe fit SAMPLES --kernels K\` (nothing else"
echo "chosen), \`smoe render\`. ULR: \`smoe render --method ulr\`, on the training images as they are on disk (PNG, or the"
echo "photographs' JPEG) and with \`--jpeg Q\` (the images coded as JPEG of quality Q, their bytes counted). Validation is the fit's own PSNR on the held-out training views, before they join"
echo "the training for its final iterations."
echo
for set in $SETS; do
  read -r DS PROXY < <(prepare "$set") || continue
  dir="$WORK/$set"
  mkdir -p "$dir/r"
  log "$set: preprocess"
  [ "${FIDELITY_REUSE:-0}" = 1 ] && [ -f "$dir/samples/index.json" ] || "$SMOE" preprocess "$DS" --proxy "$PROXY" --out "$dir/samples" >/dev/null
  declare -A FIT=()
  renders=()
  for k in $KERNELS; do
    log "$set: SMoE $k kernels"
    FIT[$k]=$(smoe_row "$dir" "$dir/samples" "$PROXY" "$DS" "$k" "$k")
    renders+=("$dir/r/smoe-$k")
  done
  log "$set: baselines"
  # baseline NAME FLAGS...: one baseline render, added to the table (kept with FIDELITY_REUSE=1;
  # the depth oracle needs depth maps, which a real capture does not have).
  baseline() {
    local name=$1
    shift
    if [ "${FIDELITY_REUSE:-0}" != 1 ] || [ ! -f "$dir/r/$name/timing.json" ]; then
      "$SMOE" render "$@" --dataset "$DS" --split test --out "$dir/r/$name" >"$dir/$name.log" 2>&1 ||
        { log "$set: $name: $(tail -n 1 "$dir/$name.log")"; return 0; }
    fi
    renders+=("$dir/r/$name")
  }
  baseline ulr --method ulr --proxy "$PROXY"
  baseline nearest --method nearest --proxy "$PROXY"
  baseline ulr-depth --method ulr --geometry depth --proxy "$PROXY"
  for q in $JPEG; do baseline "ulr-q$q" --method ulr --jpeg "$q" --proxy "$PROXY"; done
  rm -rf "$dir/cmp" "$dir/cmp-1pct"
  "$SMOE" eval "${renders[@]}" --dataset "$DS" --split test --out "$dir/cmp" >/dev/null 2>&1
  cmps=("$dir/cmp/comparison.json")
  if [ "$set" = mixer ] && [ -f "$DATASETS/mixer_cycles/proxy_1pct.glb" ]; then
    # The coarser proxy in a comparison of its own: rd.svg shows one proxy.
    log "$set: the 1 % proxy"
    P1="$DATASETS/mixer_cycles/proxy_1pct.glb"
    [ "${FIDELITY_REUSE:-0}" = 1 ] && [ -f "$dir/samples-1pct/index.json" ] || "$SMOE" preprocess "$DS" --proxy "$P1" --out "$dir/samples-1pct" >/dev/null
    kmax=${KERNELS##* }
    FIT[1pct]=$(smoe_row "$dir" "$dir/samples-1pct" "$P1" "$DS" "$kmax" "1pct")
    renders+=("$dir/r/smoe-1pct")
    baseline ulr-1pct --method ulr --proxy "$P1"
    "$SMOE" eval "$dir/r/smoe-1pct" "$dir/r/ulr-1pct" --dataset "$DS" --split test --out "$dir/cmp-1pct" >/dev/null 2>&1
    cmps+=("$dir/cmp-1pct/comparison.json")
  fi
  echo "### $(describe "$set")"
  echo
  echo "| renders | method | size | bits per training pixel | PSNR (dB) | PSNR fg (dB) | SSIM | validation PSNR (dB) | fit (s) | ms per frame |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  for r in "${renders[@]}"; do
    label=$(basename "$r")
    tag=${label#smoe-}
    fit="- -"
    [ "$tag" != "$label" ] && fit=${FIT[$tag]}
    python3 - "$label" "$fit" "${cmps[@]}" <<'PY'
import json, sys
label, fit = sys.argv[1], sys.argv[2].split()
rows = [r for path in sys.argv[3:] for r in json.load(open(path))["rows"]]
r = next(x for x in rows if x["label"] == label)
z = r.get("size", {})
method = r["method"] + (" (%d kernels)" % r["kernels"] if r.get("kernels") else "") + (" (JPEG q%d)" % r["jpeg_quality"] if r.get("jpeg_quality") else "")
if label.endswith("1pct"): method += ", proxy_1pct.glb"
size = "%d kB %s" % (round(z["bytes"] / 1000), z["what"]) if z else "-"
bpp = "%.3f" % z["bits_per_pixel"] if z else "-"
val = fit[1] if fit[1] != "-" else "-"
secs = fit[0] if fit[0] != "-" else "-"
print("| %s | %s | %s | %s | %.2f | %.2f | %.4f | %s | %s | %.1f |" % (label, method, size, bpp, r["psnr"], r.get("psnr_fg", float("nan")), r["ssim"], val, secs, r.get("frame_ms", 0)))
PY
  done
  echo
  if [ "${FIDELITY_IMAGES:-0}" = 1 ] && [ "$set" = mixer ]; then
    cp "$dir/cmp/rd.svg" docs/images/rd-mixer.svg
    # Contact sheets at a README's size (ground truth | render | error, a row per view).
    for r in "smoe-${KERNELS##* }" ulr; do
      "$SMOE" eval "$dir/r/$r" --dataset "$DS" --split test --thumbnail 96 --out "$dir/sheet-$r" >/dev/null 2>&1
      cp "$dir/sheet-$r/contact-sheet.png" "docs/images/contact-sheet-mixer-${r%%-*}.png"
    done
  fi
  unset FIT
done
