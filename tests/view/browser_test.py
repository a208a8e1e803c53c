#!/usr/bin/env python3
# The viewer end to end in a real browser (issue 24): a tiny model made by the smoe CLI, `smoe
# view` on a free port, and headless Chromium driven over the DevTools protocol
# (tests/view/viewer_driver.py) loads the page; mouse drags of real input events (press, moves,
# release) orbit the camera. Passes when
#   - the page starts at a test camera, its ground truth shown beside the render, the frame not
#     flat, and without input no frame arrives and the image stays exactly the same;
#   - each of three drags (1 from the test camera, 2 to the right, 3 back to the left by as much)
#     advances the page's frame counter by at least two (a preview while moving, then the
#     refined frame) and ends on a refined frame at full resolution with no error line;
#   - the screenshot of the image after drag 1 differs from the one before it, and so does the one
#     after drag 2 from the one after drag 1 (mean absolute difference and share of changed pixels
#     above the bounds below); drag 1 left the data-set camera, so the ground truth is hidden;
#   - drags 2 and 3 turned the camera by as much as the pixels dragged (every move reached the
#     page), and after drag 3 the image is again the one after drag 1;
#   - the page reported no error (uncaught exception, console.error, failed load), and Ctrl-C
#     then stops the server (exit status 0).
# Registered by CMakeLists.txt only where Chromium was found; by hand:
#   python3 tests/view/browser_test.py --smoe build/smoe --chromium /usr/bin/chromium [--out DIR]
import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from viewer_driver import DriverError, Chromium, Viewer, read_png  # noqa: E402

# Bounds on the change a drag makes. The tiny scene covers about a third of its black image; the
# drags below measured 42.1 levels and 29.9 % (drag 1), 18.9 levels and 16.3 % (drag 2), and a
# drag cut short by the browser's drag and drop 3.8 levels and 2.8 % (the orbit check catches
# that one). Without input the image stays exactly the same, so these bounds are far above noise.
MIN_MEAN_ABS_DIFF = 2.0     # in 8-bit levels over the image's pixels and channels
MIN_CHANGED_SHARE = 0.02    # pixels whose largest channel difference exceeds CHANGED_LEVELS
CHANGED_LEVELS = 24
MAX_RETURN_MEAN_ABS_DIFF = 0.5   # a drag and one back by as much: the same camera up to rounding
MAX_RETURN_CHANGED_SHARE = 0.005
ORBIT_RAD_PER_PIXEL = 0.01   # the page's orbit (page.cpp: a drag of dx pixels turns by -dx * 0.01)
MIN_FIRST_FRAME_STDDEV = 5.0  # the first frame is not one flat colour
DEADLINE_S = 240            # the whole test; cleanup still runs (ctest's TIMEOUT is longer)


class Failed(Exception):
    pass


def check(cond, message):
    if not cond:
        raise Failed(message)


def run(cmd, log):
    with open(log, "ab") as f:
        if subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL) != 0:
            raise Failed("%s failed; its output: %s" % (" ".join(cmd[:2]), open(log, errors="replace").read()[-3000:]))


def tiny_model(smoe, d):
    """A 96-kernel model of the built-in scene `tiny` with its data set and proxy, in a few seconds."""
    log = d + "/make.log"
    run([smoe, "capture", "tiny", "--rig", "sphere", "--inward", "--count", "24", "--holdout", "3",
         "--res", "96x80", "--spp", "2", "--out", d + "/ds"], log)
    run([smoe, "proxy", "tiny", "--ratio", "0.5", "--out", d + "/proxy.glb"], log)
    run([smoe, "preprocess", d + "/ds", "--proxy", d + "/proxy.glb", "--out", d + "/samples"], log)
    run([smoe, "fit", d + "/samples", "--kernels", "96", "--max-iters", "12", "--seed", "3", "--out", d + "/m.smoe"], log)


# The page's state, read the way a user reads it (the stats' "frames N" line, the image element),
# and its camera (cam: eye, target, up).
STATE = """(() => { const v = document.getElementById("view"), s = document.getElementById("stats").textContent,
  g = document.getElementById("gt");
  const m = /frames\\s+(\\d+)/.exec(s), r = v.getBoundingClientRect();
  return { frames: m ? Number(m[1]) : 0, moving: s.includes("(moving)"), complete: nReq > 0 && Number(v.dataset.shown || 0) === nReq,
           natural: [v.width, v.height], rect: [r.left, r.top, r.width, r.height],
           groundTruth: g.offsetWidth > 0 && g.complete && g.naturalWidth > 0,
           eye: cam.eye, target: cam.target, up: cam.up,
           error: document.getElementById("err").textContent }; })()"""


def image_shot(browser, state, path):
    x, y, w, h = state["rect"]
    png = browser.screenshot({"x": x, "y": y, "width": w, "height": h})
    open(path, "wb").write(png)
    return read_png(png)


def compare(a, b):
    """(mean absolute difference in levels, share of pixels changed by more than CHANGED_LEVELS)."""
    (wa, ha, ch, pa), (wb, hb, _, pb) = a, b
    check((wa, ha) == (wb, hb), "screenshots of %dx%d and %dx%d" % (wa, ha, wb, hb))
    total, changed = 0, 0
    for i in range(0, len(pa), ch):
        d = [abs(pa[i + c] - pb[i + c]) for c in range(3)]
        total += sum(d)
        changed += max(d) > CHANGED_LEVELS
    n = wa * ha
    return total / (3 * n), changed / n


def drag_and_refine(browser, before, line, out, n, steps=8):
    """Drag n along line = (x0, y0, x1, y1) in fractions of the image as it is before the drag, in
    whole pixels per move (so a drag back by as much is exact); waits for the refined frame;
    returns (state, screenshot, pixels dragged sideways)."""
    x, y, w, h = before["rect"]
    x0, y0 = round(x + line[0] * w), round(y + line[1] * h)
    x1, y1 = x0 + steps * round((line[2] - line[0]) * w / steps), y0 + steps * round((line[3] - line[1]) * h / steps)
    browser.drag(x0, y0, x1, y1, steps)
    # A preview (a third of the resolution) is drawn at the full frame's size: the view keeps
    # its size while it moves (checked when the preview is on screen now; it may move sideways:
    # the ground truth beside a test camera's frame goes when the camera moves).
    during = browser.evaluate(STATE)
    if during["moving"] and during["complete"]:
        check(during["natural"][0] < before["natural"][0], "a preview of %s while moving, the frame %s"
              % (during["natural"], before["natural"]))
        check(all(abs(during["rect"][i] - before["rect"][i]) <= 1 for i in (2, 3)),
              "the preview is shown at %s, the frame at %s" % (during["rect"], before["rect"]))
        print("browser test: drag %d: the preview of %s is shown at the frame's size" % (n, during["natural"]))
    refined = "(() => { const s = %s; return s.frames >= %d && s.complete && !s.moving && s; })()" % (
        STATE, before["frames"] + 2)
    after = browser.wait_for(refined, 60, "the refined frame after drag %d" % n)
    # Settled: no frame for longer than the page's 250 ms refine delay (a refine in the middle of a
    # slow drag would otherwise pass for the last one).
    deadline = time.monotonic() + 60
    while True:
        browser.pump(0.4)
        again = browser.wait_for(refined, 60, "the refined frame after drag %d" % n)
        if again["frames"] == after["frames"]:
            break
        check(time.monotonic() < deadline, "drag %d: frames still arriving after 60 s" % n)
        after = again
    print("browser test: drag %d: frames %d -> %d" % (n, before["frames"], after["frames"]))
    check(after["natural"] == before["natural"], "refined frame of %s, before the drag %s" % (after["natural"], before["natural"]))
    check(not after["error"], "the page shows an error: " + after["error"])
    return after, image_shot(browser, after, "%s/after-drag-%d.png" % (out, n)), x1 - x0


def expect_orbit(before, after, dx, what):
    """A sideways drag of dx pixels turns the camera by -dx * ORBIT_RAD_PER_PIXEL about its up axis."""
    sub = lambda a, b: [a[i] - b[i] for i in range(3)]
    dot = lambda a, b: sum(a[i] * b[i] for i in range(3))
    cross = lambda a, b: [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    u = [c / dot(before["up"], before["up"]) ** 0.5 for c in before["up"]]
    flat = lambda v: sub(v, [dot(v, u) * c for c in u])  # v without its part along up
    p0, p1 = flat(sub(before["eye"], before["target"])), flat(sub(after["eye"], after["target"]))
    turned, expected = math.atan2(dot(u, cross(p0, p1)), dot(p0, p1)), -dx * ORBIT_RAD_PER_PIXEL
    print("browser test: %s of %d pixels turned the camera by %.4f rad (expected %.4f)" % (what, dx, turned, expected))
    check(abs(turned - expected) < 1e-6, "%s: the camera turned by %.4f rad, not %.4f: not every move reached the page"
          % (what, turned, expected))


def expect_changed(a, b, what):
    mean, share = compare(a, b)
    print("browser test: %s: mean absolute difference %.1f levels, %.1f %% of pixels changed by more than %d"
          % (what, mean, 100 * share, CHANGED_LEVELS))
    check(mean >= MIN_MEAN_ABS_DIFF, "%s: the image hardly changed: mean difference %.2f < %g" % (what, mean, MIN_MEAN_ABS_DIFF))
    check(share >= MIN_CHANGED_SHARE, "%s: only %.1f %% of pixels changed (< %g %%)" % (what, 100 * share, 100 * MIN_CHANGED_SHARE))


def stddev(img):
    w, h, ch, p = img
    vals = [p[i + c] for i in range(0, len(p), ch) for c in range(3)]
    mean = sum(vals) / len(vals)
    return (sum((v - mean) ** 2 for v in vals) / len(vals)) ** 0.5


def on_deadline(signum, frame):
    raise Failed("the test took longer than %d s" % DEADLINE_S)


def on_term(signum, frame):
    raise Failed("stopped by SIGTERM")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--smoe", required=True)
    ap.add_argument("--chromium", required=True)
    ap.add_argument("--out", help="folder for the two screenshots and the logs (kept); default: none kept")
    a = ap.parse_args()
    signal.signal(signal.SIGALRM, on_deadline)
    signal.signal(signal.SIGTERM, on_term)  # ctest or a user stopping it: clean up as on failure
    signal.alarm(DEADLINE_S)
    t0 = time.monotonic()
    work = tempfile.mkdtemp(prefix="smoe-browser-test-")
    out = a.out or work
    os.makedirs(out, exist_ok=True)
    server = browser = None
    try:
        tiny_model(a.smoe, work)
        t_model = time.monotonic() - t0
        server = Viewer(a.smoe, [work + "/m.smoe", "--proxy", work + "/proxy.glb", "--dataset", work + "/ds"],
                        work + "/view.log")
        browser = Chromium(a.chromium, 800, 500, log_path=out + "/chromium.log")
        browser.navigate(server.url)
        # The start camera is a test camera: the render with its ground truth beside it.
        first = browser.wait_for("(() => { const s = %s; return s.frames >= 1 && s.complete && !s.moving && "
                                 "s.groundTruth && s; })()" % STATE, 60, "the first frame and its ground truth")
        shot_a = image_shot(browser, first, out + "/a.png")
        sd = stddev(shot_a)
        check(sd >= MIN_FIRST_FRAME_STDDEV, "the first frame is nearly flat (standard deviation %.1f)" % sd)

        # Without input nothing changes: no frame arrives, the image stays the same.
        browser.pump(0.5)
        still = browser.evaluate(STATE)
        check(still["frames"] == first["frames"], "frames %d -> %d without input" % (first["frames"], still["frames"]))
        check(compare(shot_a, image_shot(browser, still, out + "/a-again.png")) == (0, 0),
              "the image changed without input")

        # Drag 1, from the test camera: a free camera, its image differs, the ground truth hidden.
        second, shot_b, _ = drag_and_refine(browser, first, (0.1, 0.5, 0.9, 0.6), out, 1)
        check(not second["groundTruth"], "a free camera, yet the ground truth is still shown")
        expect_changed(shot_a, shot_b, "drag 1")
        # Drag 2 to the right and drag 3 back to the left by as much: a changed view, then the same
        # view as before them again, which holds only if every move of both drags reached the page
        # (an image's native drag and drop once cancelled the pointer after a few pixels).
        third, shot_c, dx = drag_and_refine(browser, second, (0.3, 0.5, 0.7, 0.5), out, 2)
        expect_changed(shot_b, shot_c, "drag 2")
        expect_orbit(second, third, dx, "drag 2")
        after, shot_d, dx = drag_and_refine(browser, third, (0.7, 0.5, 0.3, 0.5), out, 3)
        expect_orbit(third, after, dx, "drag 3")
        mean, share = compare(shot_b, shot_d)
        print("browser test: drag 3 back to drag 2's start: mean absolute difference %.2f levels, %.2f %% of pixels "
              "changed by more than %d" % (mean, 100 * share, CHANGED_LEVELS))
        check(mean <= MAX_RETURN_MEAN_ABS_DIFF and share <= MAX_RETURN_CHANGED_SHARE,
              "drag 3 did not undo drag 2 (mean difference %.2f, %.2f %% changed)" % (mean, 100 * share))
        errors = browser.errors()
        check(not errors, "the page reported errors:\n  " + "\n  ".join(errors))
        status = server.close()
        check(status == 0 and "view: stopped" in server.log(),
              "smoe view did not stop cleanly on Ctrl-C (exit status %s): %s" % (status, server.log()[-2000:]))
        print("browser test: passed in %.1f s (%.1f s making the model)" % (time.monotonic() - t0, t_model))
        return 0
    except (Failed, DriverError) as e:
        print("browser test FAILED: %s" % e, file=sys.stderr)
        if browser:
            for err in browser.errors():
                print("  page: " + err, file=sys.stderr)
        if a.out:
            print("  (screenshots and logs in %s)" % out, file=sys.stderr)
        return 1
    finally:
        signal.alarm(0)
        if browser:
            browser.close()
        if server:
            server.close()
        if a.out and os.path.exists(work + "/view.log"):
            shutil.copy(work + "/view.log", out + "/view.log")
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
