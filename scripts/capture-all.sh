#!/usr/bin/env bash
# Captures a small but complete data set of every built-in scene (`smoe scene list`) and of every
# shared real glTF model in ../shared/assets (ASSETS.md), then checks that each data set is
# complete: transforms.json with the three split lists, the expected number of training and
# held-out views, and every frame's colour PNG, depth EXR and object-ID PNG present and non-empty.
# Issue 2 ("done when"): `smoe capture` produces a complete data set of every built-in scene and
# of the shared real models.
#
# Usage: scripts/capture-all.sh [SMOE_BINARY] [OUT_DIR]
#   defaults: build/smoe, a temporary folder removed at exit (give OUT_DIR to keep the sets).
# Environment: ASSETS (default ../shared/assets), RES (64x64), VIEWS (8), HOLDOUT (2), SPP (4).
# Prints one line per scene and exits non-zero when any capture or check failed.
set -euo pipefail
SMOE=${1:-build/smoe}
OUT=${2:-}
ASSETS=${ASSETS:-../shared/assets}
RES=${RES:-64x64}
VIEWS=${VIEWS:-8}
HOLDOUT=${HOLDOUT:-2}
SPP=${SPP:-4}
if [ -z "$OUT" ]; then
  OUT=$(mktemp -d)
  trap 'rm -rf "$OUT"' EXIT
fi
mkdir -p "$OUT"
[ -x "$SMOE" ] || { echo "capture-all: no smoe binary at '$SMOE' (build it first)" >&2; exit 2; }

# Every scene: built-in names first, then the real glTF models. OBJ meshes in assets/obj are not
# scenes (smoe reads glTF 2.0 only) and are reported as skipped.
scenes=()
while IFS=$'\t' read -r name _; do scenes+=("$name"); done < <("$SMOE" scene list)
if [ -d "$ASSETS" ]; then
  while IFS= read -r f; do scenes+=("$f"); done < <(find "$ASSETS" -maxdepth 2 \( -name '*.glb' -o -name '*.gltf' \) | sort)
else
  echo "capture-all: no assets folder '$ASSETS': capturing the built-in scenes only" >&2
fi

# check_dataset DIR: prints nothing and returns 0 when the set is complete, else prints why.
check_dataset() {
  local dir=$1 tj=$1/transforms.json
  [ -s "$tj" ] || { echo "no transforms.json"; return 1; }
  local key
  for key in train_filenames val_filenames test_filenames background depth_type objects frames; do
    grep -q "\"$key\"" "$tj" || { echo "transforms.json has no '$key'"; return 1; }
  done
  local info
  info=$("$SMOE" info "$dir") || { echo "smoe info failed"; return 1; }
  local want="views: $((VIEWS + HOLDOUT)) ($((VIEWS + HOLDOUT)) with images), train $VIEWS, val $HOLDOUT, test $HOLDOUT"
  grep -qF "$want" <<<"$info" || { echo "expected '$want', smoe info says: $(grep views: <<<"$info")"; return 1; }
  local kind path
  for kind in file_path depth_file_path object_id_file_path; do
    local count=0
    while IFS= read -r path; do
      [ -s "$dir/$path" ] || { echo "missing or empty $kind '$path'"; return 1; }
      count=$((count + 1))
    done < <(grep -o "\"$kind\": *\"[^\"]*\"" "$tj" | sed 's/.*: *"\(.*\)"/\1/')
    [ "$count" -eq $((VIEWS + HOLDOUT)) ] || { echo "$count frames with $kind, expected $((VIEWS + HOLDOUT))"; return 1; }
  done
  return 0
}

failed=0
passed=0
for s in "${scenes[@]}"; do
  name=$(basename "$s")
  name=${name%.*}
  dir="$OUT/$name"
  log="$OUT/$name.log"
  start=$(date +%s.%N)
  if ! "$SMOE" capture "$s" --rig sphere --inward --count "$VIEWS" --holdout "$HOLDOUT" --res "$RES" --spp "$SPP" \
      --out "$dir" >"$log" 2>&1; then
    echo "FAIL  $name: capture exited non-zero: $(tail -n 1 "$log")"
    failed=$((failed + 1))
    continue
  fi
  if why=$(check_dataset "$dir"); then
    end=$(date +%s.%N)
    printf 'ok    %-28s %s (%.1f s)\n' "$name" "$(grep -o '[0-9]* objects' "$log" | head -n 1)" "$(awk -v s="$start" -v e="$end" 'BEGIN { print e - s }')"
    passed=$((passed + 1))
  else
    echo "FAIL  $name: $why"
    failed=$((failed + 1))
  fi
done
if [ -d "$ASSETS/obj" ]; then
  for f in "$ASSETS"/obj/*.obj; do
    [ -e "$f" ] && echo "skip  $(basename "$f"): OBJ, not a glTF scene (smoe capture reads .gltf/.glb)"
  done
fi
echo "capture-all: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
