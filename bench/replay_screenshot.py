"""Screenshot of the rerun web viewer showing a run's recording (for the README).

Usage (needs Debian's chromium and `pip install playwright` in any environment; neither is
a dependency of sstt_mj):

    sstt replay RUN_FOLDER --port 9090 &          # serves the web viewer on 127.0.0.1
    python bench/replay_screenshot.py OUT.png [--wait 60] [--url ADDRESS]

It opens the address ``sstt replay`` prints (``--url``; by default the one for ports 9090
and 9876): the web viewer with ``?url=rerun+http://127.0.0.1:9876/proxy``, the viewer's
gRPC server as its data source, which loads the recording with its blueprint. The
viewer is WebAssembly drawn by a software rasterizer (SwiftShader) in headless Chromium,
so it needs tens of seconds to load and draw a 90 s recording (a 10 s one: about 45 s on
a loaded two-core machine).
"""

import argparse
import time
import urllib.parse

from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--viewer", default="http://127.0.0.1:9090")
    ap.add_argument("--data", default="rerun+http://127.0.0.1:9876/proxy")
    ap.add_argument("--url", default=None, help="the whole address sstt replay printed "
                    "(overrides --viewer and --data)")
    ap.add_argument("--wait", type=float, default=60.0)
    a = ap.parse_args()
    url = a.url or f"{a.viewer}/?url={urllib.parse.quote(a.data, safe='')}"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_page(viewport={"width": 1800, "height": 1000})
        page.goto(url)
        time.sleep(a.wait)
        page.screenshot(path=a.out)
        browser.close()


if __name__ == "__main__":
    main()
