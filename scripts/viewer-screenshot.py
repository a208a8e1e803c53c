#!/usr/bin/env python3
# README's picture of the viewer (docs/images/viewer.png): `smoe view` on a 4000-kernel model of
# mixer_cycles, its page in headless Chromium (tests/view/viewer_driver.py) at the data set's
# first test camera, the render beside the ground truth, the timings and frame count beside them.
# Usage (from the project root): scripts/viewer-screenshot.py [--smoe build/smoe]
#   [--model M.smoe --proxy P.glb --dataset D] [--out docs/images/viewer.png]
# Without --model it fits one in a temporary folder (on 2 cores: preprocess 2 s, fit 2 minutes).
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(ROOT, "tests", "view"))
from viewer_driver import Chromium, Viewer  # noqa: E402

# The image and the ground truth complete, the frame refined (not a preview).
READY = """(() => { const v = document.getElementById("view"), g = document.getElementById("gt");
  return /frames\\s+\\d+/.test(document.getElementById("stats").textContent) && nReq > 0 && Number(v.dataset.shown || 0) === nReq
    && g.complete && g.naturalWidth > 0 && g.offsetWidth > 0 && !document.getElementById("stats").textContent.includes("(moving)"); })()"""


def main():
    mixer = os.path.join(ROOT, "..", "shared", "datasets", "mixer_cycles")
    ap = argparse.ArgumentParser(description="Writes the README's screenshot of smoe view's page.")
    ap.add_argument("--smoe", default="build/smoe")
    ap.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    ap.add_argument("--model", help="a model to show; default: fit 4000 kernels on mixer_cycles")
    ap.add_argument("--proxy", default=os.path.join(mixer, "proxy.glb"))
    ap.add_argument("--dataset", default=mixer)
    ap.add_argument("--out", default="docs/images/viewer.png")
    a = ap.parse_args()
    if not a.chromium:
        sys.exit("viewer-screenshot: no chromium (scripts/install-deps.sh installs it)")
    work = tempfile.mkdtemp(prefix="smoe-viewer-screenshot-")
    try:
        model = a.model
        if not model:
            model = work + "/m4000.smoe"
            print("viewer-screenshot: fitting %s (4000 kernels)" % model)
            for cmd in ([a.smoe, "preprocess", a.dataset, "--proxy", a.proxy, "--out", work + "/samples"],
                        [a.smoe, "fit", work + "/samples", "--kernels", "4000", "--quiet", "--out", model]):
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
        with Viewer(a.smoe, [model, "--proxy", a.proxy, "--dataset", a.dataset], work + "/view.log") as server, \
                Chromium(a.chromium, 960, 600, log_path=work + "/chromium.log") as browser:
            browser.navigate(server.url)
            browser.wait_for(READY, 120, "the first frame and its ground truth")
            browser.pump(0.5)
            errors = browser.errors()
            if errors:
                sys.exit("viewer-screenshot: the page reported errors:\n  " + "\n  ".join(errors))
            with open(a.out, "wb") as f:
                f.write(browser.screenshot())
        print("viewer-screenshot: wrote %s (%d bytes)" % (a.out, os.path.getsize(a.out)))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
