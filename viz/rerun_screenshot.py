"""A screenshot of a recording in the Rerun web viewer, taken by headless Chromium (the picture in docs/watching.md).

    python -m viz.rerun_screenshot runs/<run>/rollouts.rrd docs/watching.png [--size 1600x1000] [--wait 200]

Serves rerun's own web viewer (``rerun --serve-web``) and the file over HTTP, opens the viewer on the file in
``chromium --headless`` (WebGL through SwiftShader: no GPU needed) and saves what the page shows after ``--wait``
seconds, through the DevTools protocol: long enough for the viewer to load the file and play its time cursor to
the end (docs/watching.png waited 200 s on this loaded 2-core machine; 45 s showed the welcome page, 110 s the
cursor half-way). Needs ``chromium`` (``apt-get install chromium``).
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import urllib.request
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from maeact.recording.segments import rerun_cli


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve_file(path: Path, port: int) -> ThreadingHTTPServer:
    """Serve ``path``'s folder over HTTP with CORS (the viewer's page is another origin) in a thread."""

    class Handler(SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw) -> None:
            super().__init__(*a, directory=str(path.resolve().parent), **kw)

        def end_headers(self) -> None:
            self.send_header("Access-Control-Allow-Origin", "*")
            super().end_headers()

        def log_message(self, *a) -> None:
            return None

    server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def _wait_http(url: str, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while True:
        try:
            urllib.request.urlopen(url, timeout=2).read()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise RuntimeError(f"{url} did not answer within {seconds:.0f} s") from None
            time.sleep(0.5)


async def _capture(devtools: int, url: str, wait: float, size: tuple[int, int]) -> bytes:
    import websockets

    targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{devtools}/json", timeout=10).read())
    page = next(t for t in targets if t["type"] == "page")
    async with websockets.connect(page["webSocketDebuggerUrl"], max_size=1 << 28) as ws:
        ids = iter(range(1, 1 << 30))

        async def call(method: str, **params) -> dict:
            n = next(ids)
            await ws.send(json.dumps({"id": n, "method": method, "params": params}))
            while True:
                message = json.loads(await ws.recv())
                if message.get("id") == n:
                    return message.get("result", {})

        width, height = size
        await call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=url)
        await asyncio.sleep(wait)
        shot = await call("Page.captureScreenshot", format="png")
        return base64.b64decode(shot["data"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--size", default="1600x1000", help="WxH of the page")
    parser.add_argument("--wait", type=float, default=200.0, help="seconds to let the viewer load and draw")
    args = parser.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if chromium is None:
        raise SystemExit("error: no chromium found; install it with `apt-get install chromium`")
    web, grpc, devtools, files = _free_port(), _free_port(), _free_port(), _free_port()
    viewer = subprocess.Popen([*rerun_cli(), "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    server = _serve_file(args.recording, files)
    profile = tempfile.mkdtemp(prefix="chromium-")
    width, height = (int(x) for x in args.size.split("x"))
    browser = subprocess.Popen([chromium, "--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
                                f"--remote-debugging-port={devtools}", f"--user-data-dir={profile}",
                                f"--window-size={width},{height}", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        _wait_http(f"http://127.0.0.1:{web}", 60)
        _wait_http(f"http://127.0.0.1:{devtools}/json/version", 60)
        source = urllib.request.quote(f"http://127.0.0.1:{files}/{args.recording.name}", safe="")
        url = f"http://127.0.0.1:{web}/?url={source}&renderer=webgl"
        png = asyncio.run(_capture(devtools, url, args.wait, (width, height)))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(png)
        print(f"wrote {args.out} ({len(png) / 1e3:.0f} kB) from {url}")
    finally:
        server.shutdown()
        browser.terminate()
        viewer.terminate()
        browser.wait(10)
        viewer.wait(10)
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()
