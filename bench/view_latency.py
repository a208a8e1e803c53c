#!/usr/bin/env python3
# BENCHMARKS.md's "Viewer" section, input to displayed frame (issue 24's "the time from input to a
# new frame on the page below 50 ms"): `smoe view` on a model, its page in headless Chromium
# (tests/view/viewer_driver.py), and DRAGS left-button drags of real input events, each MOVES
# pointer moves of STEP pixels sideways spaced INTERVAL ms (a user's 60 Hz mouse: 16 ms), the
# direction alternating from drag to drag. The page's own timestamps (window.smoeStats,
# src/view/page.cpp; performance.now()) give, for every camera change, the time until the first
# frame whose request carries that camera is shown: createImageBitmap() resolved, the canvas
# drawn, and the next animation frame began (the one that paints it). Reported, pooled over all
# drags:
#   preview  input -> first frame showing it, at the preview resolution the page asks for while
#            moving (a third of the chosen one), p50 / p95 / p99, from the input event's timeStamp
#            (when the browser received it; Chromium delivers pointer moves aligned to animation
#            frames) and from its handler (when the camera changed), and preview frames per second
#            while dragging (frames shown from the drag's first move to its last preview);
#   refined  the full-resolution frame after the camera stops: last move -> shown (the page waits
#            250 ms on purpose before asking) and its request -> shown;
#   where the preview latency goes (medians): waiting for the frame in flight before the request
#            goes out, the server's render call and JPEG encode (its X-Smoe-* headers), the rest of
#            the round trip until the headers arrive (HTTP, loopback, scheduling), the body, the
#            image's decode, and decode -> the painting frame.
# Usage (from the project root):
#   bench/view_latency.py [--smoe build/smoe] [--model M.smoe --proxy P.glb --dataset D]
#     [--threads N] [--res camera|512x512|1280x720|1920x1080] [--drags 30] [--moves 50]
#     [--interval-ms 16] [--step-px 4] [--json OUT.json]
# Without --model it fits the 96-kernel model of the built-in scene `tiny` that
# tests/view/browser_test.py uses (a few seconds). The 16000-kernel mixer_cycles model of the other
# viewer numbers (bench/view.sh fits it the same way):
#   build/smoe preprocess ../shared/datasets/mixer_cycles --proxy ../shared/datasets/mixer_cycles/proxy.glb --out /tmp/mc/samples
#   build/smoe fit /tmp/mc/samples --kernels 16000 --quiet --out /tmp/mc/m16000.smoe
#   bench/view_latency.py --model /tmp/mc/m16000.smoe --proxy ../shared/datasets/mixer_cycles/proxy.glb \
#     --dataset ../shared/datasets/mixer_cycles --threads 2
import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(ROOT, "tests", "view"))
from viewer_driver import Chromium, DriverError, Viewer  # noqa: E402
from browser_test import tiny_model  # noqa: E402

# The last frame asked for is the refined one, carries the last camera change and is shown.
SETTLED = """(() => { const f = smoeStats.frames, i = smoeStats.inputs, last = f[f.length - 1];
  return !!last && !last.preview && last.shown !== undefined && (!i.length || last.seq >= i[i.length - 1].seq)
    && f.length; })()"""
RECT = """(() => { const r = document.getElementById("view").getBoundingClientRect();
  return [r.left, r.top, r.width, r.height]; })()"""


def pct(values, p):
    """The p-th percentile (linear between closest ranks); nan for no values."""
    if not values:
        return float("nan")
    v = sorted(values)
    k = (len(v) - 1) * p / 100
    lo = int(k)
    return v[lo] + (v[min(lo + 1, len(v) - 1)] - v[lo]) * (k - lo)


def settle(browser, what, quiet_s=0.4):
    """Waits for the refined frame of the last camera, then until no frame arrives for quiet_s."""
    n = browser.wait_for(SETTLED, 120, what)
    while True:
        browser.pump(quiet_s)
        again = browser.wait_for(SETTLED, 120, what)
        if again == n:
            return
        n = again


def one_drag(browser, d, a):
    """Drag d: press at the image's centre, a.moves moves of ±a.step_px spaced a.interval_ms, release.
    Returns the page's inputs and frames of the drag and the achieved move spacing (ms)."""
    browser.evaluate("smoeStats.take(), 0")
    x, y, w, h = browser.evaluate(RECT)
    sign = 1 if d % 2 == 0 else -1
    x0 = round(x + w / 2 - sign * a.step_px * a.moves / 2)
    y0 = round(y + h / 2)
    mouse = lambda kind, px, **kw: browser.page("Input.dispatchMouseEvent", dict({"type": kind, "x": px, "y": y0}, **kw))
    mouse("mouseMoved", x0)
    mouse("mousePressed", x0, button="left", buttons=1, clickCount=1)
    start, sent = time.monotonic(), []
    for i in range(1, a.moves + 1):
        left = start + i * a.interval_ms / 1000 - time.monotonic()
        if left > 0:
            browser.pump(left)
        sent.append(time.monotonic())
        mouse("mouseMoved", x0 + sign * a.step_px * i, button="left", buttons=1)
    mouse("mouseReleased", x0 + sign * a.step_px * a.moves, button="left", buttons=0, clickCount=1)
    settle(browser, "the refined frame after drag %d" % d)
    got = browser.evaluate("smoeStats.take()")
    spacing = [1000 * (b - a_) for a_, b in zip(sent, sent[1:])]
    return got["inputs"], got["frames"], spacing


def analyse(drags):
    """Per input the first shown frame carrying its camera; per drag fps and the refined frame."""
    out = {k: [] for k in ("preview", "preview_event", "wait", "render", "encode", "roundtrip", "body", "decode",
                           "paint", "bytes", "fps", "refined_after_last_move", "refined_request", "refined_render",
                           "inputs_per_drag", "previews_per_drag", "spacing", "superseded", "res_preview",
                           "res_refined", "not_preview", "handler")}
    for inputs, frames, spacing in drags:
        moves = [i for i in inputs if i["kind"] == "orbit"]
        shown = [f for f in frames if f.get("shown") is not None]
        out["superseded"].append(sum(1 for f in frames if f.get("superseded")))
        out["spacing"] += spacing
        out["inputs_per_drag"].append(len(moves))
        previews = [f for f in shown if f["preview"]]
        out["previews_per_drag"].append(len(previews))
        for f in previews:
            out["render"].append(f["render"])
            out["encode"].append(f["encode"])
            out["roundtrip"].append(f["headers"] - f["sent"] - f["render"] - f["encode"])
            out["body"].append(f["body"] - f["headers"])
            out["decode"].append(f["decoded"] - f["body"])
            out["paint"].append(f["shown"] - f["decoded"])
            out["bytes"].append(f["bytes"])
            out["res_preview"].append(f["res"])
        for i in moves:
            f = next((f for f in shown if f["seq"] >= i["seq"]), None)
            if f is None:
                continue
            if not f["preview"]:
                out["not_preview"].append(i["seq"])
                continue
            out["preview"].append(f["shown"] - i["t"])
            if i.get("ts") is not None:
                out["preview_event"].append(f["shown"] - i["ts"])
                out["handler"].append(i["t"] - i["ts"])
            out["wait"].append(f["sent"] - i["t"])
        if moves and previews:
            span = previews[-1]["shown"] - moves[0]["t"]
            if span > 0:
                out["fps"].append(1000 * len(previews) / span)
        refined = [f for f in shown if not f["preview"] and moves and f["seq"] >= moves[-1]["seq"]]
        if refined:
            r = refined[0]
            out["refined_after_last_move"].append(r["shown"] - moves[-1]["t"])
            out["refined_request"].append(r["shown"] - r["sent"])
            out["refined_render"].append(r["render"])
            out["res_refined"].append(r["res"])
    return out


def main():
    ap = argparse.ArgumentParser(description="Input-to-displayed-frame latency of smoe view's page in headless Chromium.")
    ap.add_argument("--smoe", default="build/smoe")
    ap.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    ap.add_argument("--model", help="default: the tiny 96-kernel model of tests/view/browser_test.py")
    ap.add_argument("--proxy")
    ap.add_argument("--dataset")
    ap.add_argument("--threads", type=int, default=os.cpu_count(), help="smoe view --threads (default: all cores)")
    ap.add_argument("--res", default="camera", help="the page's resolution choice (default: the camera's own)")
    ap.add_argument("--drags", type=int, default=30)
    ap.add_argument("--moves", type=int, default=50, help="pointer moves per drag")
    ap.add_argument("--interval-ms", type=float, default=16.0, help="between moves (a 60 Hz mouse: 16)")
    ap.add_argument("--step-px", type=int, default=4, help="pixels per move (the orbit turns 0.01 rad per pixel)")
    ap.add_argument("--window", default="1280x800", help="the browser's window in CSS pixels")
    ap.add_argument("--json", help="also write every statistic here")
    a = ap.parse_args()
    if not a.chromium:
        sys.exit("view_latency: no chromium (scripts/install-deps.sh installs it)")
    work = tempfile.mkdtemp(prefix="smoe-view-latency-")
    try:
        if a.model:
            model, args = a.model, [a.model] + (["--proxy", a.proxy] if a.proxy else []) + (
                ["--dataset", a.dataset] if a.dataset else [])
        else:
            print("view_latency: fitting the tiny model", file=sys.stderr)
            tiny_model(a.smoe, work)
            model, args = "tiny (96 kernels)", [work + "/m.smoe", "--proxy", work + "/proxy.glb", "--dataset", work + "/ds"]
        ww, wh = map(int, a.window.split("x"))
        with Viewer(a.smoe, args + ["--threads", str(a.threads)], work + "/view.log") as server, \
                Chromium(a.chromium, ww, wh, log_path=work + "/chromium.log") as browser:
            browser.navigate(server.url)
            settle(browser, "the first frame")
            if a.res != "camera":
                ok = browser.evaluate("""(() => { const s = document.getElementById("res");
                  if (![...s.options].some((o) => o.value === %s)) return false;
                  s.value = %s; s.dispatchEvent(new Event("change")); return true; })()""" % (json.dumps(a.res), json.dumps(a.res)))
                if not ok:
                    sys.exit("view_latency: the page offers no resolution %s" % a.res)
                browser.pump(0.1)
                settle(browser, "the frame at %s" % a.res)
            drags = [one_drag(browser, d, a) for d in range(a.drags)]
            errors = browser.errors()
            if errors:
                sys.exit("view_latency: the page reported errors:\n  " + "\n  ".join(errors))
            listening = [l for l in server.log().splitlines() if "http://" in l][:1]
        s = analyse(drags)
        med = lambda k: statistics.median(s[k]) if s[k] else float("nan")
        common = lambda k: max(set(s[k]), key=s[k].count) if s[k] else "?"
        print("view_latency: %s; %s; %d threads; page resolution %s: preview %s, refined %s; %d drags of %d moves of %d px "
              "every %g ms (achieved median %.1f ms), %s window" % (
                  model, listening[0].strip() if listening else "", a.threads, a.res, common("res_preview"),
                  common("res_refined"), a.drags, a.moves, a.step_px, a.interval_ms, med("spacing"), a.window))
        print("view_latency: inputs seen per drag (median) %g, preview frames shown per drag %g, frames replaced before "
              "shown %d, inputs first shown by a refined frame %d" % (
                  med("inputs_per_drag"), med("previews_per_drag"), sum(s["superseded"]), len(s["not_preview"])))
        print()
        print("| frame | resolution | p50 (ms) | p95 (ms) | p99 (ms) | frames per second while dragging | target |")
        print("|---|---|---|---|---|---|---|")
        print("| preview, input event -> shown | %s | %.1f | %.1f | %.1f | %.1f | < 50 ms |" % (
            common("res_preview"), pct(s["preview_event"], 50), pct(s["preview_event"], 95), pct(s["preview_event"], 99),
            med("fps")))
        print("| preview, its handler -> shown | %s | %.1f | %.1f | %.1f | | |" % (
            common("res_preview"), pct(s["preview"], 50), pct(s["preview"], 95), pct(s["preview"], 99)))
        print("| refined, last move -> shown (250 ms wait included) | %s | %.1f | %.1f | %.1f | | |" % (
            common("res_refined"), pct(s["refined_after_last_move"], 50), pct(s["refined_after_last_move"], 95),
            pct(s["refined_after_last_move"], 99)))
        print("| refined, its request -> shown | %s | %.1f | %.1f | %.1f | | |" % (
            common("res_refined"), pct(s["refined_request"], 50), pct(s["refined_request"], 95),
            pct(s["refined_request"], 99)))
        print()
        print("Where a preview's input -> shown goes (medians, ms): waiting for the frame in flight %.1f, render call %.1f, "
              "encode %.1f, rest of the round trip to the headers %.1f, body %.1f, decode %.1f, decode -> painting "
              "frame %.1f; before them, the event's timeStamp -> its handler %.1f; %.0f bytes per preview. Refined render "
              "call %.1f." % (med("wait"), med("render"), med("encode"), med("roundtrip"), med("body"), med("decode"),
                             med("paint"), med("handler"), med("bytes"), med("refined_render")))
        if a.json:
            with open(a.json, "w") as f:
                json.dump({"model": model, "threads": a.threads, "res": a.res, "stats": s}, f)
        return 0
    except DriverError as e:
        print("view_latency: %s" % e, file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
