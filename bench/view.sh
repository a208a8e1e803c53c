#!/usr/bin/env bash
# BENCHMARKS.md's "Viewer" section (issue 24): starts `smoe view` on a model and drives it over
# loopback with one keep-alive connection, one frame in flight (as the page does), for a bounded
# number of frames along an orbit; reports frames per second and latency percentiles (request
# sent to last byte received: render, encode, transfer) at 512x512 and 1920x1080, JPEG q85.
# Usage: bench/view.sh [BUILD [WORK_DIR]]   (MODEL, PROXY, DATASET override the mixer_cycles model
#        that bench/fidelity.sh fits; VIEW_FRAMES frames per size, default 200)
set -euo pipefail
NAME=view
source "$(dirname "$0")/common.sh" "$@"
DATASETS=${SMOE_DATASETS:-../shared/datasets}
M="$DATASETS/mixer_cycles"
MODEL=${MODEL:-$WORK/m16000.smoe}
PROXY=${PROXY:-$M/proxy.glb}
DATASET=${DATASET:-$M}
FRAMES=${VIEW_FRAMES:-200}
if [ ! -f "$MODEL" ]; then
  log "fitting $MODEL (16000 kernels on mixer_cycles)"
  "$SMOE" preprocess "$DATASET" --proxy "$PROXY" --out "$WORK/samples" >/dev/null
  "$SMOE" fit "$WORK/samples" --kernels 16000 --quiet --out "$MODEL" >/dev/null
fi
"$SMOE" view "$MODEL" --proxy "$PROXY" --dataset "$DATASET" --port 0 >"$WORK/view.log" 2>&1 &
pid=$!
trap 'kill -INT $pid 2>/dev/null; wait $pid 2>/dev/null || true' EXIT
for _ in $(seq 100); do grep -q "http://" "$WORK/view.log" 2>/dev/null && break; sleep 0.2; done
port=$(grep -o "127.0.0.1:[0-9]*" "$WORK/view.log" | head -1 | cut -d: -f2)
[ -n "$port" ] || { log "the viewer did not start: $(cat "$WORK/view.log")"; exit 1; }
echo "## Viewer (smoe view over loopback)"
echo
echo "Command: \`bash bench/view.sh\` ($DATE, $THREADS threads): \`smoe view\` on the 16000-kernel mixer_cycles model"
echo "(proxy.glb), one client on one keep-alive connection with one frame in flight, $FRAMES frames per row along an"
echo "orbit around the mixer (every frame a new camera), JPEG quality 85. Latency: request sent to last byte received."
echo
echo "| resolution | frames per second | p50 (ms) | p95 (ms) | p99 (ms) | render call (ms, median) | of it ray cast + shade | encode (ms, median) | target |"
echo "|---|---|---|---|---|---|---|---|---|"
python3 - "$port" "$FRAMES" <<'PY'
import http.client, math, statistics, sys, time
port, frames = int(sys.argv[1]), int(sys.argv[2])
conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
for res, target in (("512x512", ">= 30 fps"), ("1920x1080", "<= 150 ms")):
    lat, render, cast, enc = [], [], [], []
    t0 = time.perf_counter()
    for i in range(frames):
        a = 2 * math.pi * i / frames
        eye = "%.5f,%.5f,%.5f" % (0.55 * math.sin(a), 0.35, 0.55 * math.cos(a))
        s = time.perf_counter()
        conn.request("GET", "/frame?eye=%s&look_at=0,0.12,0&fov=40&res=%s&quality=85" % (eye, res))
        r = conn.getresponse()
        body = r.read()
        lat.append(1000 * (time.perf_counter() - s))
        if r.status != 200: sys.exit("frame %d: HTTP %d %s" % (i, r.status, body[:200]))
        render.append(float(r.getheader("X-Smoe-Render-Ms")))
        cast.append(float(r.getheader("X-Smoe-Raycast-Ms")) + float(r.getheader("X-Smoe-Shade-Ms")))
        enc.append(float(r.getheader("X-Smoe-Encode-Ms")))
    wall = time.perf_counter() - t0
    q = statistics.quantiles(lat, n=100)
    print("| %s | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %s |" % (res, frames / wall, q[49], q[94], q[98],
          statistics.median(render), statistics.median(cast), statistics.median(enc), target))
PY
