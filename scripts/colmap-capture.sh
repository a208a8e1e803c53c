#!/usr/bin/env bash
# Solves camera poses of a folder of photographs with COLMAP (Debian 12's `colmap` package, CPU
# only, headless): SIFT feature extraction with one camera shared by all images, exhaustive
# matching, incremental mapping. Leaves OUT_DIR in the layout COLMAP, 3DGS and smoe's COLMAP
# reader use:
#   OUT_DIR/images/            copies of the input images (the names the model refers to)
#   OUT_DIR/masks/STEM.png     with --masks: copies of the masks (the LLFF and smoe naming)
#   OUT_DIR/colmap_masks/      with --masks: the masks as COLMAP names them (NAME.EXT.png)
#   OUT_DIR/sparse/0/          cameras.bin, images.bin, points3D.bin (the largest model)
#   OUT_DIR/sparse_txt/0/      the same model as text, for inspection
#   OUT_DIR/database.db        COLMAP's features and matches
#   OUT_DIR/logs/STEP.log      each step's output
# Prints the wall time of each step and a summary (registered images, points, reprojection error).
#
# Usage: scripts/colmap-capture.sh IMAGES_DIR OUT_DIR [--threads N] [--masks MASKS_DIR]
#   --threads N        threads for COLMAP's extraction, matching and mapping (default: all cores)
#   --masks MASKS_DIR  foreground masks, STEM.png (LLFF, smoe) or NAME.EXT.png (COLMAP) per
#                      image, 0 = background: features are extracted only where the mask is not
#                      0. Needed for turntable captures (the object turns, the background stays
#                      put, so unmasked background features contradict the object's motion).
# OUT_DIR must not already hold a database.db or sparse/ (delete them or pick another folder).
#
# Camera model: SIMPLE_PINHOLE (one focal f, principal point at the image centre), one camera for
# all images. 3DGS and smoe read it as is (3DGS reads only PINHOLE and SIMPLE_PINHOLE; OPENCV
# needs `colmap image_undistorter` first). PINHOLE and OPENCV refine fx and fy separately, and
# with a narrow field of view and one ring of views (a turntable) the two drift apart: on
# ethiopian_head/images_8 PINHOLE ended at fx/fy = 753/1128 (or 708/6829 in a split-off model)
# and OPENCV at 757/949, with orientations 7-11 degrees off the data set's own poses, where
# SIMPLE_PINHOLE gives 2.6 degrees at the same reprojection error. Distortion of an ordinary lens
# is small at a few hundred pixels per side and the data barely constrain it.
# Features: small images (e.g. 8x downscales) give few SIFT features, so the peak threshold is
# lowered (0.004, default 0.0067) and DSP-SIFT (affine shape, domain-size pooling; CPU only) and
# guided matching are used; without them the weakest links of a ring (shiny or featureless
# sides) break and 5-22 of 66 images stay unregistered.
set -euo pipefail

die() { echo "colmap-capture: $*" >&2; exit 1; }
usage() { echo "usage: scripts/colmap-capture.sh IMAGES_DIR OUT_DIR [--threads N] [--masks MASKS_DIR]" >&2; exit 2; }

[ $# -ge 2 ] || usage
IMAGES=$1
OUT=$2
shift 2
THREADS=-1
MASKS=
while [ $# -gt 0 ]; do
  case $1 in
    --threads) [ $# -ge 2 ] || usage; THREADS=$2; shift 2 ;;
    --masks) [ $# -ge 2 ] || usage; MASKS=$2; shift 2 ;;
    *) usage ;;
  esac
done
[[ $THREADS =~ ^(-1|[1-9][0-9]*)$ ]] || die "--threads wants a positive integer, not '$THREADS'"

command -v colmap >/dev/null ||
  die "colmap is not installed: apt-get install colmap (Debian 12; scripts/install-deps.sh does not list it)"
[ -d "$IMAGES" ] || die "no images folder '$IMAGES'"
[ -z "$MASKS" ] || [ -d "$MASKS" ] || die "no masks folder '$MASKS'"
if [ -e "$OUT/database.db" ] || [ -e "$OUT/sparse" ]; then
  die "'$OUT' already holds database.db or sparse/: delete them or choose another OUT_DIR"
fi

export QT_QPA_PLATFORM=offscreen  # COLMAP links Qt; no display is needed for these commands
mkdir -p "$OUT/images" "$OUT/sparse" "$OUT/sparse_txt/0" "$OUT/logs"

# The images: regular files with an image extension, copied so that OUT_DIR stands alone.
n=0
for f in "$IMAGES"/*; do
  [ -f "$f" ] || continue
  case ${f,,} in *.jpg | *.jpeg | *.png | *.tif | *.tiff) cp -L "$f" "$OUT/images/"; n=$((n + 1)) ;; esac
done
[ "$n" -gt 0 ] || die "no .jpg, .jpeg, .png, .tif or .tiff images in '$IMAGES'"
MASK_ARGS=()
if [ -n "$MASKS" ]; then
  mkdir -p "$OUT/masks" "$OUT/colmap_masks"
  for f in "$OUT"/images/*; do
    name=${f##*/}
    m=$MASKS/${name%.*}.png
    [ -f "$m" ] || m=$MASKS/$name.png
    [ -f "$m" ] || die "no mask for $name in '$MASKS' (${name%.*}.png or $name.png)"
    cp -L "$m" "$OUT/masks/${name%.*}.png"
    cp -L "$m" "$OUT/colmap_masks/$name.png"
  done
  MASK_ARGS=(--ImageReader.mask_path "$OUT/colmap_masks")
fi
echo "colmap-capture: $n images from $IMAGES into $OUT"

# step COMMAND ARGS...: runs `colmap COMMAND ARGS...` with its output in logs/COMMAND.log and
# prints the wall time; on failure prints the log's tail and returns non-zero.
step() {
  local log=$OUT/logs/$1.log t0 rc=0
  t0=$(date +%s.%N)
  colmap "$@" >"$log" 2>&1 || rc=$?
  printf 'colmap-capture: %-18s %8.1f s\n' "$1" "$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')"
  if [ "$rc" -ne 0 ]; then tail -n 20 "$log" >&2; fi
  return "$rc"
}

DB=$OUT/database.db
step feature_extractor --database_path "$DB" --image_path "$OUT/images" \
  --ImageReader.camera_model SIMPLE_PINHOLE --ImageReader.single_camera 1 "${MASK_ARGS[@]}" \
  --SiftExtraction.peak_threshold 0.004 --SiftExtraction.estimate_affine_shape 1 \
  --SiftExtraction.domain_size_pooling 1 \
  --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads "$THREADS" ||
  die "feature extraction failed: see $OUT/logs/feature_extractor.log"
step exhaustive_matcher --database_path "$DB" \
  --SiftMatching.guided_matching 1 --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$THREADS" ||
  die "matching failed: see $OUT/logs/exhaustive_matcher.log"
# The mapper fails (or writes nothing) when no pair of images can start a model.
if ! step mapper --database_path "$DB" --image_path "$OUT/images" --output_path "$OUT/sparse" \
  --Mapper.num_threads "$THREADS" || [ ! -f "$OUT/sparse/0/images.bin" ]; then
  die "the mapper registered no model (too few matches or overlap?): see $OUT/logs/mapper.log"
fi

# Registered images of model folder $1 (from model_analyzer's "Registered images: N").
registered() { colmap model_analyzer --path "$1" 2>&1 | sed -n 's/.*Registered images: *//p'; }

# Several models when the images fall apart into unconnected groups: keep the largest as 0.
best=0
bestn=$(registered "$OUT/sparse/0")
for m in "$OUT"/sparse/[1-9]*; do
  [ -d "$m" ] || continue
  k=$(registered "$m")
  echo "colmap-capture: warning: extra model $m ($k images)" >&2
  if [ "$k" -gt "$bestn" ]; then best=${m##*/}; bestn=$k; fi
done
if [ "$best" != 0 ]; then
  mv "$OUT/sparse/0" "$OUT/sparse/tmp" && mv "$OUT/sparse/$best" "$OUT/sparse/0" && mv "$OUT/sparse/tmp" "$OUT/sparse/$best"
  echo "colmap-capture: model $best was the largest; it is now sparse/0" >&2
fi

step model_converter --input_path "$OUT/sparse/0" --output_path "$OUT/sparse_txt/0" --output_type TXT ||
  die "model_converter failed: see $OUT/logs/model_converter.log"
step model_analyzer --path "$OUT/sparse/0" || die "model_analyzer failed: see $OUT/logs/model_analyzer.log"
echo "colmap-capture: registered $bestn of $n images"
grep -E "Points|Mean reprojection error|Mean track length" "$OUT/logs/model_analyzer.log" | sed 's/^.*\] *//; s/^/colmap-capture: /'
