#!/usr/bin/env bash
# Regenerates the README images in docs/images/ (small PNGs, 256x256):
#   capture-view.png    a training view of the default scene, as `smoe capture` writes it;
#   points-left.png,
#   points-right.png    the point viewer (`smoe render SAMPLES --method points`) from two novel
#                       viewpoints 1.26 m apart: the highlights on the spheres move with the viewer;
#   points-flat.png     the same samples flattened onto the plane z = 0 (`--flatten z`), seen from
#                       the left viewpoint, and
#   points-flat-side.png  flattened, seen from above and to the side: every sample lies on z = 0.
# Usage: scripts/make-readme-images.sh [SMOE_BINARY]   (from the project root; default build/smoe)
# Takes about two minutes on two cores; intermediate data go to a temporary folder.
set -euo pipefail
SMOE=${1:-build/smoe}
OUT=docs/images
[ -x "$SMOE" ] || { echo "make-readme-images: no smoe binary at '$SMOE' (build it first)" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$OUT"
SCENE=$("$SMOE" scene list | head -n 1 | cut -f 1)  # the default scene (still-life)

# A dense planar rig in front of the scene, looking at it (-Z) from 2 m at the height of the
# spheres (y = -0.15): 13 x 9 cameras 0.15 m apart, i.e. 4.3 degrees apart seen from the scene,
# so that the point viewer's default 4-degree opening angle finds a sample in nearly every
# direction between the cameras. The cameras look straight ahead, so a surface point is seen only
# by cameras within 2 m x tan(fov / 2) of it sideways: a 60-degree fov lets the novel viewpoints
# below lie 1.26 m apart; 384x384 keeps 6 mm per pixel at 2 m.
RIG=(--inward --radius 2 --center 0,-0.15,0 --fov 60 --res 384x384)
"$SMOE" capture "$SCENE" --rig plane "${RIG[@]}" --grid 13x9 --baseline 0.15 --spp 16 --out "$TMP/set" >/dev/null
"$SMOE" proxy "$SCENE" --ratio 0.05 --out "$TMP/proxy.glb" >/dev/null
"$SMOE" preprocess "$TMP/set" --proxy "$TMP/proxy.glb" --out "$TMP/samples" >/dev/null

# The example training view: one camera 2.2 m in front of the scene, raised by a 14-degree tilt
# of the rig about its centre, so that it looks down on the spheres (a set of one training view).
"$SMOE" capture "$SCENE" --rig plane --inward --grid 1 --radius 2.2 --center 0,-0.06,0 --rotate -14,0,0 --fov 40 \
  --res 256x256 --spp 16 --out "$TMP/example" >/dev/null
cp "$TMP/example/images/0000.png" "$OUT/capture-view.png"

# Two novel cameras on the rig's plane (z = 2, y = -0.15), 1.26 m apart (x = -0.87 and +0.39, not on
# a training camera), both looking at the chrome and red spheres (x = -0.56 and -0.28) with an
# 18-degree fov: the chrome sphere's reflections and the red sphere's highlight move over their
# surfaces as the viewer moves, the table's and backdrop's texture does not.
CLOSE=(--look-at -0.42,-0.30,0 --fov 18 --res 256x256)
"$SMOE" render "$TMP/samples" --method points --eye -0.87,-0.15,2 "${CLOSE[@]}" --out "$TMP/left" >/dev/null
"$SMOE" render "$TMP/samples" --method points --eye 0.39,-0.15,2 "${CLOSE[@]}" --out "$TMP/right" >/dev/null
cp "$TMP/left/camera.png" "$OUT/points-left.png"
cp "$TMP/right/camera.png" "$OUT/points-right.png"

# Flattened onto z = 0 (about the spheres' centres): from the left viewpoint it is a planar light
# field focused on that plane (spheres sharp, the backdrop 0.44 m behind it no longer exact);
# from above and to the side it is one flat sheet of samples.
"$SMOE" render "$TMP/samples" --method points --flatten z --flatten-at 0 --eye -0.87,-0.15,2 "${CLOSE[@]}" \
  --out "$TMP/flat" >/dev/null
cp "$TMP/flat/camera.png" "$OUT/points-flat.png"
# (--angle 180 draws every sample: no training camera looked from there.)
"$SMOE" render "$TMP/samples" --method points --flatten z --flatten-at 0 --angle 180 \
  --eye 2.2,1.4,1.4 --look-at 0,-0.15,0 --fov 30 --res 256x256 --out "$TMP/flat-side" >/dev/null
cp "$TMP/flat-side/camera.png" "$OUT/points-flat-side.png"

du -ch "$OUT"/*.png | tail -n 1 | sed 's/\ttotal/ in docs\/images/'
