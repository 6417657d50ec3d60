"""JupyterLab on localhost driven by a real browser (Debian's Chromium, headless, through
Playwright): the harness of test_widget_browser.py and of scripts/widget-speed.py.

`Lab` serves a folder with JupyterLab in this Python's environment; `Page` opens a notebook in
it, runs its cells, and drags on vge.show's canvas."""

from __future__ import annotations

import base64
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from typing import Any, Dict, List, Optional

import numpy as np

CHROMIUM = os.environ.get("VGE_CHROMIUM", "/usr/bin/chromium")

#: Chromium's flags on a machine with a closed network (no background connections, no GPU).
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def missing() -> Optional[str]:
    """What the browser test needs and this machine lacks, or None."""
    for mod in ("jupyterlab", "playwright", "anywidget"):
        try:
            __import__(mod)
        except ImportError:
            return f"the Python package {mod} is missing (pip install jupyterlab playwright anywidget)"
    if not os.path.exists(CHROMIUM):
        return f"{CHROMIUM} is missing (apt-get install chromium)"
    return None


def notebook(path: pathlib.Path, cells: List[str]) -> None:
    """Writes a notebook of code cells for this environment's python3 kernel."""
    nb = {
        "nbformat": 4,
        "nbformat_minor": 5,
        "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
        "cells": [
            {"cell_type": "code", "id": f"c{i}", "metadata": {}, "execution_count": None, "outputs": [], "source": c}
            for i, c in enumerate(cells)
        ],
    }
    path.write_text(json.dumps(nb))


class Lab:
    """JupyterLab serving `root` on a free localhost port, stopped on exit."""

    def __init__(self, root: pathlib.Path) -> None:
        self.root = root
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.token = base64.b16encode(os.urandom(12)).decode().lower()
        self.home = pathlib.Path(tempfile.mkdtemp(prefix="vge-lab-"))
        env = dict(os.environ, JUPYTER_CONFIG_DIR=str(self.home / "config"), JUPYTER_RUNTIME_DIR=str(self.home / "runtime"))
        env["JUPYTER_DATA_DIR"] = str(self.home / "data")
        env["IPYTHONDIR"] = str(self.home / "ipython")
        # The kernel is this Python (its environment's vge), whatever python3 is on PATH.
        spec = self.home / "data" / "kernels" / "python3"
        spec.mkdir(parents=True)
        (spec / "kernel.json").write_text(
            json.dumps({"argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"], "display_name": "Python 3", "language": "python"})
        )
        self.log = open(self.home / "lab.log", "w")
        self.proc = subprocess.Popen(
            [
                sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={self.port}", "--ip=127.0.0.1",
                f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={root}",
                "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
            ] + (["--allow-root"] if os.geteuid() == 0 else []),
            env=env, stdout=self.log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        end = time.monotonic() + 120
        while True:
            try:
                urllib.request.urlopen(f"{self.url}/api/status?token={self.token}", timeout=2).read()
                break
            except OSError:
                if self.proc.poll() is not None or time.monotonic() > end:
                    raise RuntimeError(f"JupyterLab did not start: {self.logs()}") from None
                time.sleep(0.3)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def logs(self) -> str:
        self.log.flush()
        return (self.home / "lab.log").read_text()[-4000:]

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()
        shutil.rmtree(self.home, ignore_errors=True)

    def __enter__(self) -> "Lab":
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()


class Page:
    """A notebook of `lab` open in headless Chromium."""

    def __init__(self, lab: Lab, name: str, width: int = 1400, height: int = 1000) -> None:
        from playwright.sync_api import sync_playwright

        self.lab = lab
        self._pw = sync_playwright().start()
        # Playwright gives the browser a new, empty profile of its own.
        self.browser = self._pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        self.page = self.browser.new_page(viewport={"width": width, "height": height})
        self.page.goto(f"{lab.url}/lab/tree/{name}?token={lab.token}")
        self.page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=120_000)
        # JupyterLab may ask which kernel to start: this environment's Python 3.
        try:
            self.page.get_by_role("button", name="Select", exact=True).click(timeout=15_000)
        except Exception:  # no dialog: the notebook's kernelspec was started as it is
            pass
        self.page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=120_000)

    def run_all(self) -> None:
        """Runs every cell in order (Shift+Enter in each)."""
        n = self.page.locator(".jp-Notebook .jp-CodeCell").count()
        for i in range(n):
            self.page.locator(".jp-Notebook .jp-CodeCell .jp-InputArea-editor").nth(i).click()
            self.page.keyboard.press("Shift+Enter")

    def widget(self, timeout_ms: int = 180_000) -> Any:
        """The widget's root element, once it shows a frame."""
        self.page.wait_for_selector(".vge-show.vge-drawn", timeout=timeout_ms)
        return self.page.locator(".vge-show").first

    def state(self) -> Dict[str, Any]:
        """The widget's state (its element's vgeState): frames drawn, the request shown, full or not, the
        camera of the frame shown, the latencies measured."""
        d: Dict[str, Any] = self.page.eval_on_selector(".vge-show", "e => e.vgeState || {}")
        return {
            "frames": int(d.get("frames", 0)),
            "shown": int(d.get("shown", -1)),
            "full": bool(d.get("full", False)),
            "camera": d.get("camera"),
            "latencies": list(d.get("latencies", [])),
            "widths": list(d.get("widths", [])),
            "renders": list(d.get("renders", [])),
        }

    def canvas_pixels(self) -> np.ndarray:
        """The canvas as an (H, W, 3) uint8 array, read back from the page."""
        import vge

        url: str = self.page.eval_on_selector(".vge-show canvas", "c => c.toDataURL('image/png')")
        data = base64.b64decode(url.split(",", 1)[1])
        with tempfile.TemporaryDirectory() as d:
            p = pathlib.Path(d) / "canvas.png"
            p.write_bytes(data)
            return np.asarray(vge.read_image(p))[:, :, :3]

    def drag(self, dx: float, dy: float, steps: int, step_ms: float, shift: bool = False) -> None:
        """A left-button drag from the canvas's centre by (dx, dy) in `steps` moves,
        `step_ms` apart (a person's hand moves the mouse at about 60 events a second)."""
        box = self.page.locator(".vge-show canvas").bounding_box()
        assert box is not None
        x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        m = self.page.mouse
        if shift:
            self.page.keyboard.down("Shift")
        m.move(x0, y0)
        m.down()
        for i in range(1, steps + 1):
            m.move(x0 + dx * i / steps, y0 + dy * i / steps)
            self.page.wait_for_timeout(step_ms)
        m.up()
        if shift:
            self.page.keyboard.up("Shift")

    def hand(self, dx: float, seconds: float, rate: float = 60.0) -> float:
        """A drag by `dx` pixels across the canvas over `seconds`, as a hand makes it: pointer
        events dispatched in the page at `rate` a second (Playwright's own mouse waits for
        each event's round trip, slower than a hand when the page is busy). Returns the
        drag's length in seconds, as the page timed it."""
        ms: float = self.page.eval_on_selector(
            ".vge-show canvas",
            """(c, [dx, seconds, rate]) => new Promise((done) => {
                const r = c.getBoundingClientRect();
                const x0 = r.left + r.width / 2, y = r.top + r.height / 2;
                const ev = (type, x) => c.dispatchEvent(new PointerEvent(type, {
                    bubbles: true, clientX: x, clientY: y, pointerId: 7, button: 0, buttons: 1 }));
                const n = Math.round(seconds * rate);
                const t0 = performance.now();
                ev("pointerdown", x0);
                let i = 0;
                const tick = setInterval(() => {
                    i += 1;
                    ev("pointermove", x0 + (dx * i) / n);
                    if (i >= n) {
                        clearInterval(tick);
                        ev("pointerup", x0 + dx);
                        done(performance.now() - t0);
                    }
                }, 1000 / rate);
            })""",
            [dx, seconds, rate],
        )
        return ms / 1000

    def settle(self, timeout_s: float = 120.0) -> Dict[str, Any]:
        """Waits for a full-size frame that stays the one shown for a second."""
        end = time.monotonic() + timeout_s
        last = None
        since = time.monotonic()
        while time.monotonic() < end:
            s = self.state()
            key = (s["frames"], s["full"])
            if key != last:
                last, since = key, time.monotonic()
            elif s["full"] and time.monotonic() - since > 1.0:
                return s
            time.sleep(0.1)
        raise AssertionError(f"the widget did not settle: {self.state()}")

    def close(self) -> None:
        self.browser.close()
        self._pw.stop()
