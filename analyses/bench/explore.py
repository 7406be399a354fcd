"""Benchmark: `rtplan explore`'s speed on the bundled model, against the targets of issue 26.

1. Server: a re-solve request (``POST /api/solve``) for N slider positions of P(stop) at the
   choice, to ``rtplan explore`` running as its own process (as a user starts it) over one
   kept-alive HTTP connection (as a page's requests go), and the same edits through the API
   in-process (what the server computes, without HTTP): the 50th and 95th percentiles
   (target: 95th <= 20 ms).
2. Browser (headless Chromium, Debian's chromium and chromium-driver): the page's load until
   its first answer is drawn (target <= 1 s), and N moves of a slider by the keyboard, each
   as soon as the last is drawn (a drag: the front and the rule wait for a rest), each from
   the ``change`` to the first frame after the redraw as the page measures it with
   ``performance.now()`` (target: 95th <= 100 ms).

    python analyses/bench/explore.py [--moves 60]
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def percentiles(ms) -> str:
    ms = np.asarray(ms)
    return f"p50 {np.percentile(ms, 50):6.1f} ms, p95 {np.percentile(ms, 95):6.1f} ms"


def post(connection: http.client.HTTPConnection, path: str, body: dict) -> None:
    connection.request("POST", path, body=json.dumps(body).encode(),
                       headers={"Content-Type": "application/json"})
    reply = connection.getresponse()
    reply.read()
    if reply.status != 200:
        raise SystemExit(f"explore.py: {path} answered {reply.status}")


@contextlib.contextmanager
def explore_process():
    """``rtplan explore --no-browser`` on a free port, as its own process, until the block
    ends; yields (host, port) once the page's model answers."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # its stderr kept to say why it did not start; it ends on a SIGTERM ("interrupted")
    server = subprocess.Popen([sys.executable, "-m", "rtplan", "explore", "--no-browser",
                               "--quiet", "--port", str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    server.kill()
                    raise SystemExit("explore.py: rtplan explore did not start: "
                                     + server.communicate()[1].strip()) from None
                time.sleep(0.05)
        yield "127.0.0.1", port
    finally:
        server.terminate()
        server.communicate(timeout=10)


def browser_times(driver, url: str, moves: int) -> tuple[list[float], list[float]]:
    """Five loads of the page (ms to its first answer drawn), and ``moves`` keyboard moves of
    a slider, each as soon as the last is drawn (ms from change to frame)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait
    loads = []
    for _ in range(5):
        driver.get(url + "/")
        WebDriverWait(driver, 30).until(lambda d: d.find_element(
            By.TAG_NAME, "body").get_attribute("data-ready") == "yes")
        loads.append(driver.execute_script("return performance.now()"))
    slider = driver.find_element(By.ID, "range-choice.stop")
    for i in range(moves):
        slider.send_keys(Keys.ARROW_RIGHT if i % 2 == 0 else Keys.ARROW_LEFT)
        # the next move as soon as the page has drawn: a slider dragged, not stepped
        WebDriverWait(driver, 30, poll_frequency=0.01).until(
            lambda d, n=i + 1: d.execute_script("return window.explorer.timings.length") >= n)
    return loads, driver.execute_script("return window.explorer.timings")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=60, help="slider positions (N)")
    args = parser.parse_args()
    from rtplan.explore.api import Explorer
    from rtplan.model import load_model
    model = load_model()
    edits = [{"choice.stop": round(0.2 + 0.2 * i / args.moves, 4)} for i in range(args.moves)]

    explorer = Explorer(model)
    explorer.solve({"edits": edits[0]})                 # numba's loops loaded, not timed
    inside = []
    for e in edits:
        began = time.perf_counter()
        explorer.solve({"edits": e})
        inside.append(1000 * (time.perf_counter() - began))

    sys.path.insert(0, str(Path(__file__).parents[1]))
    from browser import chromium

    with explore_process() as (host, port):
        connection = http.client.HTTPConnection(host, port, timeout=60)
        post(connection, "/api/solve", {"edits": edits[0]})
        http_ms = []
        for e in edits:
            began = time.perf_counter()
            post(connection, "/api/solve", {"edits": e})
            http_ms.append(1000 * (time.perf_counter() - began))
        connection.close()
        with chromium() as driver:          # started after the server's timings
            loads, frames = browser_times(driver, f"http://{host}:{port}", args.moves)
    print(f"rtplan explore on the bundled model, {args.moves} slider positions")
    print(f"  server, in-process API solve:  {percentiles(inside)}")
    print(f"  server, POST /api/solve (HTTP): {percentiles(http_ms)}   target p95 <= 20 ms")
    print(f"  browser, change -> frame:      {percentiles(frames)}   target p95 <= 100 ms")
    print(f"  browser, page load to the first answer drawn: {min(loads):.0f}-{max(loads):.0f} "
          "ms over 5 loads   target <= 1000 ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
