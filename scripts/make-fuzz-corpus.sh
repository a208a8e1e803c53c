#!/usr/bin/env bash
# Writes the seed corpora of tests/fuzz/corpus/<target>/ (committed; tests/fuzz/README.md) from
# smoe's own outputs and small hand-written files, so that every seed's origin is on record.
# Usage: scripts/make-fuzz-corpus.sh BUILD_DIR   (a built smoe; writes tests/fuzz/corpus/*/seed-*)
set -euo pipefail
BUILD=${1:?usage: $0 BUILD_DIR}
SMOE="$BUILD/smoe"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
C="$ROOT/tests/fuzz/corpus"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
for t in gltf mesh transforms lightfield rig llff colmap samples model png; do
  mkdir -p "$C/$t"
  rm -f "$C/$t"/seed-*
done

# glTF: the built-in tiny scene as GLB and as .gltf (data: URIs), and a decimated proxy of it.
"$SMOE" scene export tiny "$T/tiny.glb" >/dev/null
"$SMOE" scene export tiny "$T/tiny.gltf" >/dev/null
"$SMOE" proxy tiny --ratio 0.3 --out "$T/proxy.glb" >/dev/null
cp "$T/tiny.glb" "$C/gltf/seed-tiny.glb"
cp "$T/tiny.gltf" "$C/gltf/seed-tiny.gltf"
cp "$T/proxy.glb" "$C/gltf/seed-proxy.glb"
printf '{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"name":"a","children":[1],"translation":[1,0,0]},{"name":"b"}]}' \
  >"$C/gltf/seed-nodes.gltf"

# Meshes: the first byte picks the reader (0 OBJ, 1 PLY, 2 STL, 3 OFF; mesh_fuzz.cpp).
{ printf '\x00'; printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1 2 3\nf 2 4 3\n'; } >"$C/mesh/seed-quad.obj"
{ printf '\x00'; printf 'o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\nf 1/1/1 2/2/2 4/3/3\n'; } >"$C/mesh/seed-polygon.obj"
{ printf '\x01'; printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n'; } >"$C/mesh/seed-ascii.ply"
{ printf '\x01'; printf 'ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n';
  printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00';
  printf '\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00'; } >"$C/mesh/seed-binary.ply"
{ printf '\x02'; printf 'solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n'; } >"$C/mesh/seed-ascii.stl"
{ printf '\x02'; head -c 80 /dev/zero; printf '\x01\x00\x00\x00';
  printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f';  # normal
  printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00';
  printf '\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00'; } >"$C/mesh/seed-binary.stl"
{ printf '\x03'; printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n'; } >"$C/mesh/seed-quad.off"

# Data sets: a transforms.json over fuzz_util's images/view0..3.png (8x6), with splits, depth
# and a fisheye variant; RIG.json files from `smoe rig`; an add-on lightfield.json written here.
cat >"$C/transforms/seed-pinhole.json" <<'J'
{"camera_model":"OPENCV","fl_x":6,"fl_y":6,"cx":4,"cy":3,"w":8,"h":6,
 "frames":[{"file_path":"images/view0.png","transform_matrix":[[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]]},
           {"file_path":"images/view1.png","transform_matrix":[[0,0,1,2],[0,1,0,0],[-1,0,0,0],[0,0,0,1]]},
           {"file_path":"images/view2.png","transform_matrix":[[1,0,0,0.5],[0,1,0,0],[0,0,1,2],[0,0,0,1]]}],
 "train_filenames":["images/view0.png","images/view1.png"],"test_filenames":["images/view2.png"]}
J
cat >"$C/transforms/seed-nerf.json" <<'J'
{"camera_angle_x":0.69,"frames":[{"file_path":"./images/view3","rotation":0.01,"transform_matrix":[[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]}
J
cat >"$C/transforms/seed-fisheye.json" <<'J'
{"camera_model":"OPENCV_FISHEYE","fl_x":2,"fl_y":2,"cx":4,"cy":3,"w":8,"h":6,"k1":0.01,"k2":0,"k3":0,"k4":0,
 "depth_unit_scale_factor":0.001,"background":[0.2,0.3,0.4],"object_names":["a","b"],
 "frames":[{"file_path":"images/view0.png","depth_file_path":"images/view1.png","mask_path":"images/view2.png",
            "transform_matrix":[[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]]}]}
J
cp "$C/transforms/seed-pinhole.json" "$C/rig/seed-transforms.json"
n=0
for r in "plane --grid 2" "cuboid --grid 1" "cylinder --rings 1 --per-ring 3" "sphere --subdiv 0" "random --count 3 --seed 4" \
         "orbit --count 3 --holdout 2" "sphere --count 4 --camera equisolid --res 16x16"; do
  n=$((n + 1))
  # shellcheck disable=SC2086
  "$SMOE" rig $r --res 8x6 --out "$T/rig$n.json" >/dev/null 2>&1 || "$SMOE" rig $r --out "$T/rig$n.json" >/dev/null
  cp "$T/rig$n.json" "$C/rig/seed-rig$n.json"
done
cat >"$C/lightfield/seed-persp.json" <<'J'
{"camera":{"type":"PERSP","lens_unit":"MILLIMETERS","focal_length":50.0,"projection_matrix":[[2.7,0,0,0],[0,2.7,0,0],[0,0,-1.0004,-0.1],[0,0,-1,0]]},
 "lf_type":"SPHERE","resolution":[8,6],"sensor_size":[36.0,36.0],
 "frames":[{"name":"view_0000f","position":[0,0,2],"rotation":[0,0,0],"world_matrix":[[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]]},
           {"name":"view_0001f","position":[2,0,0],"rotation":[0,1.5708,0],"world_matrix":[[0,0,1,2],[0,1,0,0],[-1,0,0,0],[0,0,0,1]]}]}
J
cat >"$C/lightfield/seed-fisheye.json" <<'J'
{"camera":{"type":"PANO","panorama_type":"FISHEYE_EQUISOLID","fisheye_lens":10.5,"fisheye_fov":2.0944},
 "lf_type":"CYLINDER","resolution":[8,8],"sensor_size":[36.0,36.0],
 "frames":[{"name":"view_0000f","position":[0,0,2],"rotation":[0,0,0],"world_matrix":[[3,0,0,0],[0,3,0,0],[0,0,3,2],[0,0,0,1]]}]}
J
cp "$C/lightfield/seed-persp.json" "$C/rig/seed-lightfield.json"

# LLFF: poses_bounds.npy for fuzz_util's images/view0..2.png (8x6), written byte by byte: the
# .npy v1.0 header (magic, version, little-endian header length, dict padded to 64 bytes) and
# 3 rows of 17 float64 (3x5 pose [R | t | h w f] row-major, then near and far).
npy() {  # npy FILE ROWS VALUES... (perl-base is part of every Debian system)
  local file=$1 rows=$2; shift 2
  perl -e 'my $rows = shift; my $d = "{\x27descr\x27: \x27<f8\x27, \x27fortran_order\x27: False, \x27shape\x27: ($rows, 17), }";
           my $pad = (64 - (10 + length($d) + 1) % 64) % 64;
           print "\x93NUMPY\x01\x00", pack("v", length($d) + $pad + 1), $d, " " x $pad, "\n", pack("d<*", @ARGV);' \
    -- "$rows" "$@" >"$file"
}
row() { echo 0 1 0 "$1" 6   1 0 0 0 8   0 0 -1 2 6   0.5 4; }
npy "$C/llff/seed-three.npy" 3 $(row 0) $(row 0.2) $(row 0.4)
npy "$C/llff/seed-one.npy" 1 $(row 0)

# COLMAP: [selector byte: 0 text, 1 binary][u16 LE cameras length][cameras][images]
# (colmap_fuzz.cpp) over fuzz_util's images/view0..2.png (8x6); binary files packed with perl.
colmap() {  # colmap OUT SELECTOR CAMERAS_FILE IMAGES_FILE
  local n; n=$(stat -c %s "$3")
  { printf "\\x$(printf %02x "$2")\\x$(printf %02x $((n % 256)))\\x$(printf %02x $((n / 256)))"; cat "$3" "$4"; } >"$1"
}
printf '1 PINHOLE 8 6 6 6 4 3\n2 OPENCV_FISHEYE 8 6 3 3 4 3 0.01 0 0 0\n3 SIMPLE_PINHOLE 8 6 5 4 3\n' >"$T/cameras.txt"
printf '1 1 0 0 0 0 0 2 1 view0.png\n\n2 0.99500416527802582 0 0.099833416646828155 0 0.1 0 2 2 view1.png\n1 1 -1\n3 1 0 0 0 0.2 0 2 3 view2.png\n\n' >"$T/images.txt"
colmap "$C/colmap/seed-text" 0 "$T/cameras.txt" "$T/images.txt"
perl -e 'print pack("Q<", 2), pack("l<l<Q<Q<d<4", 1, 1, 8, 6, 6, 6, 4, 3), pack("l<l<Q<Q<d<8", 2, 5, 8, 6, 3, 3, 4, 3, 0.01, 0, 0, 0)' >"$T/cameras.bin"
perl -e 'print pack("Q<", 2), pack("l<d<7l<", 1, 1, 0, 0, 0, 0, 0, 2, 1), "view0.png\0", pack("Q<", 0),
               pack("l<d<7l<", 2, 1, 0, 0, 0, 0.1, 0, 2, 2), "view1.png\0", pack("Q<d<d<q<", 1, 1, 1, -1)' >"$T/images.bin"
colmap "$C/colmap/seed-binary" 1 "$T/cameras.bin" "$T/images.bin"

# SAMPLES and MODEL.smoe from a tiny pipeline run (12 views of 12x12, 16 kernels).
"$SMOE" capture tiny --rig sphere --inward --subdiv 0 --res 12x12 --spp 1 --out "$T/ds" >/dev/null 2>&1
"$SMOE" preprocess "$T/ds" --proxy tiny --block-samples 256 --out "$T/samples" >/dev/null 2>&1
"$SMOE" fit "$T/samples" --kernels 16 --max-iters 3 --out "$T/model.smoe" >/dev/null 2>&1
"$SMOE" fit "$T/samples" --kernels 8 --max-iters 2 --lossless --out "$T/model32.smoe" >/dev/null 2>&1 || true
pack() {  # pack INDEX BLOCK OUT: [u16 LE index length][index][block] (samples_fuzz.cpp)
  local n; n=$(stat -c %s "$1")
  [ "$n" -lt 65536 ] || { echo "make-fuzz-corpus: $1 is too long for a u16 length" >&2; exit 1; }
  { printf "\\x$(printf %02x $((n % 256)))\\x$(printf %02x $((n / 256)))"; cat "$1" "$2"; } >"$3"
}
pack "$T/samples/index.json" "$T/samples/blocks-000.bin" "$C/samples/seed-tiny"
head -c 4096 "$T/samples/blocks-000.bin" >"$T/short.bin"
pack "$T/samples/index.json" "$T/short.bin" "$C/samples/seed-short-block"
cp "$T/model.smoe" "$C/model/seed-quantised.smoe"
[ -f "$T/model32.smoe" ] && cp "$T/model32.smoe" "$C/model/seed-float32.smoe"

# PNG: captured views (8-bit RGB), a 16-bit depth or object-ID map when capture wrote one, and
# oiiotool conversions to grey, grey + alpha, RGBA and 16-bit.
first=$(ls "$T/ds/images" | head -1)
cp "$T/ds/images/$first" "$C/png/seed-rgb8.png"
for f in "$T"/ds/*/*.png; do
  case "$f" in */images/*) continue ;; esac
  cp "$f" "$C/png/seed-$(basename "$(dirname "$f")").png"
  break
done
oiiotool --nosoftwareattrib "$T/ds/images/$first" --ch R -o "$C/png/seed-grey8.png"
oiiotool --nosoftwareattrib "$T/ds/images/$first" --ch R,A=1.0 -o "$C/png/seed-greyalpha8.png"
oiiotool --nosoftwareattrib "$T/ds/images/$first" --ch R,G,B,A=0.5 -o "$C/png/seed-rgba8.png"
oiiotool --nosoftwareattrib "$T/ds/images/$first" -d uint16 -o "$C/png/seed-rgb16.png"
oiiotool --nosoftwareattrib "$T/ds/images/$first" --ch R -d uint16 -o "$C/png/seed-grey16.png"
du -sh "$C"/* | sed 's|'"$ROOT"'/||'
