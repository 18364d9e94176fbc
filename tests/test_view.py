"""`mgg view`: MuJoCo's web viewer serving a shard's grasps, loaded in a real headless browser
(Debian's chromium, installed by .ci/run), stepped through from its panel, stopped cleanly."""

from __future__ import annotations

import base64
import json
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: a real shard: the Fetch on the cube, a few candidates, generated and labelled
TINY = {"run": {"grippers": ["fetch"], "objects": "builtin", "object_ids": ["cube_5cm"]},
        "planner": {"num_candidates": 4, "chains": 64}, "executor": {"jobs": 1}}


@pytest.fixture(scope="module")
def shard(tmp_path_factory):
    import mgg
    from mgg.config import config_from_dict

    out = tmp_path_factory.mktemp("view")
    cfg = config_from_dict(TINY)
    assert mgg.stages.generate(cfg, out).failed == 0
    assert mgg.stages.label(out).failed == 0
    return out / "label" / "fetch" / "cube_5cm.h5"


def _free_port() -> int:
    with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as s:
        s.bind(("::", 0))
        return int(s.getsockname()[1])


def _wait_http(url: str, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"{url} never answered")


def _refused(port: int) -> bool:
    try:
        with socket.create_connection(("localhost", port), timeout=2):
            return False
    except OSError:
        return True


def _accepts(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2):
            return True
    except OSError:
        return False


def _outside_address() -> str | None:
    """An address of this machine other than loopback (None if it has none): a UDP socket's
    source address towards a private address, which sends nothing."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))
            address = s.getsockname()[0]
    except OSError:
        return None
    return None if address.startswith("127.") or address == "0.0.0.0" else address


def _chromium_screenshot(url: str, out: Path, wait_for: tuple[str, ...], seconds: float = 90.0
                         ) -> list[str]:
    """Load ``url`` in headless chromium (software WebGL), wait until every ``wait_for`` text
    was logged on the page's console (then one second more), screenshot it into ``out``;
    the console lines."""
    from websockets.sync.client import connect

    debug = _free_port()
    profile = tempfile.mkdtemp(prefix="mgg-chromium-")
    proc = subprocess.Popen([CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                             "--enable-unsafe-swiftshader", "--window-size=1200,800",
                             f"--remote-debugging-port={debug}", f"--user-data-dir={profile}",
                             "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lines: list[str] = []
    try:
        _wait_http(f"http://127.0.0.1:{debug}/json/version", 30)
        with urllib.request.urlopen(f"http://127.0.0.1:{debug}/json") as r:
            tab = next(t for t in json.load(r) if t["type"] == "page")
        with connect(tab["webSocketDebuggerUrl"], max_size=None) as ws:
            ids = iter(range(1, 10**6))

            def note(msg: dict) -> None:
                if msg.get("method") == "Runtime.consoleAPICalled":
                    lines.extend(str(a.get("value", "")) for a in msg["params"]["args"])

            def call(method: str, **params):
                i = next(ids)
                ws.send(json.dumps({"id": i, "method": method, "params": params}))
                while True:
                    msg = json.loads(ws.recv(timeout=30))
                    if msg.get("id") == i:
                        return msg
                    note(msg)

            call("Runtime.enable")
            call("Page.navigate", url=url)
            end = time.monotonic() + seconds
            while not all(any(w in ln for ln in lines) for w in wait_for):
                assert time.monotonic() < end, f"page never logged {wait_for}: {lines[-10:]}"
                try:
                    note(json.loads(ws.recv(timeout=1)))
                except TimeoutError:
                    pass
            time.sleep(1.0)
            shot = call("Page.captureScreenshot", format="png")
            out.write_bytes(base64.b64decode(shot["result"]["data"]))
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        shutil.rmtree(profile, ignore_errors=True)
    return lines


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_view_renders_in_headless_chromium_and_stops_cleanly(shard, tmp_path):
    from mgg.report.png import read_png

    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "mgg.cli.main", "view", str(shard), "--port",
                             str(port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    said: list[str] = []
    reader = threading.Thread(target=lambda: said.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        end = time.monotonic() + 120
        while not any(s.startswith("mgg view: ") for s in said):  # the scene is being served
            assert proc.poll() is None and time.monotonic() < end, said
            time.sleep(0.2)
        _wait_http(f"http://localhost:{port}/", 30)
        lines = _chromium_screenshot(f"http://localhost:{port}/", tmp_path / "page.png",
                                     ("Model loaded and scene initialized",
                                      "First remote draw frame"))
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        reader.join(30)
        proc.stdout.close()
    out = "".join(said)
    assert proc.returncode == 0, out
    assert "mgg view: stopped" in out and "Traceback" not in out
    assert _refused(port)  # the server is gone
    assert any("WebGL 2.0" in ln for ln in lines)  # MuJoCo's renderer on the page's WebGL
    img = read_png(tmp_path / "page.png").astype(int)
    h, w, _ = img.shape
    view = img[: h - 60].copy()
    view[:280, :470] = 0  # the grasps panel
    lit = view.max(axis=2) > 60  # the scene is drawn on a black background
    assert lit.sum() > 300, f"no scene drawn ({lit.sum()} lit pixels)"
    assert len(np.unique(view[lit].reshape(-1, 3) // 16, axis=0)) > 5  # shaded, not one colour


def test_panel_steps_through_grasps(shard):
    """The panel's requests (next, previous, by number) load that grasp's recorded test."""
    from mgg.cli.view import ViewState, grasp_list, serve

    grasps = grasp_list(shard)
    assert [g.rank for g in grasps] == sorted(g.rank for g in grasps) and len(grasps) >= 2
    state = ViewState(len(grasps))
    ready, stop = threading.Event(), threading.Event()
    port = _free_port()
    t = threading.Thread(target=serve, args=(grasps, port), daemon=True,
                         kwargs={"ready": ready, "stop": stop, "state": state})
    t.start()
    try:
        assert ready.wait(120)
        assert "rank 0" in state.lines[1]
        # served to this machine only (the viewer has no authentication)
        end = time.monotonic() + 30
        while not _accepts("127.0.0.1", port):
            assert time.monotonic() < end, "the viewer never listened on 127.0.0.1"
            time.sleep(0.2)
        outside = _outside_address()
        if outside is not None:
            assert not _accepts(outside, port), f"the viewer is reachable at {outside}:{port}"
        for ask, want in ((1, 1), (-1, len(grasps) - 1)):  # next; previous from the first wraps
            state.ask(ask)
            end = time.monotonic() + 60
            while state.current != want:
                assert time.monotonic() < end, state.lines
                time.sleep(0.05)
            g = grasps[want]
            assert f"row {g.row}, rank {g.rank}" in state.lines[1]
            assert f"stored: status {g.stored['status']}" in state.lines[3]
    finally:
        stop.set()
        t.join(60)
    assert not t.is_alive() and _refused(port)


def test_view_refuses_a_folder_without_grasps(tmp_path):
    from click.testing import CliRunner

    from mgg.cli.main import cli

    r = CliRunner().invoke(cli, ["view", str(tmp_path)])
    assert r.exit_code == 2 and "no label grasps to view" in r.output


def test_view_refuses_an_address_it_cannot_serve_on(tmp_path):
    from click.testing import CliRunner

    from mgg.cli.main import cli

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for args in (["--port", str(port)], ["--host", "256.1.1.1"]):
            r = CliRunner().invoke(cli, ["view", str(tmp_path), *args])
            assert r.exit_code == 2 and "cannot serve on --host" in r.output, r.output
            assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1
