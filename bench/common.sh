# Shared by the bench/*.sh section scripts (sourced): arguments, tools, helpers.
# Usage inside a script: NAME=<script name>; source "$(dirname "$0")/common.sh" "$@"
BUILD=${1:-build}
WORK=${2:-$(mktemp -d)}
SMOE="$BUILD/smoe"
THREADS=$(nproc)
DATE=$(date -u +%Y-%m-%d)
mkdir -p "$WORK"
log() { echo "$NAME: $*" >&2; }
# json FILE PYTHON_EXPRESSION: prints the expression evaluated with d = the parsed file.
json() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }
# mean_psnr EVAL_DIR: "PSNR PSNR_FG" of an eval folder.
mean_psnr() { json "$1/eval.json" "'%.2f %.2f' % (d['mean']['psnr'], d['mean'].get('psnr_fg', float('nan')))"; }
