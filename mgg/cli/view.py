"""``mgg view``: the grasps of a run or a shard in MuJoCo's own interactive viewer, served to
a browser (MuJoCo Studio's web viewer, ``mujoco.studio.launch_web``).

Why the web viewer and not the desktop one (``mujoco.viewer``, or Studio's native window): the
datasets are made on servers and clusters without a display, and a browser reaches them
through one forwarded port (``ssh -L 8080:localhost:8080 host``); the same viewer works on a
laptop. It renders MuJoCo's own scene (the model the labeller simulates, not a re-drawn copy),
and it can be tested headless: the test starts it, loads the page in a real headless browser
and checks that the scene is drawn.

The viewer plays each grasp's fall-off test as the labeller runs it (every simulation step,
recorded by :func:`mgg.api.record_test`) and some tenths of a second past the verdict, then
plays it again; a panel steps through the grasps (previous / next / by rank) and shows the
gripper, object, status, fall time and robustness, now and as stored.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import click
import numpy as np

from mgg.cli.options import config_option
from mgg.errors import MggError


@dataclass
class Grasp:
    """One grasp the viewer can show: its shard, row, rank and stored labels."""

    shard: Path
    row: int
    rank: int
    stored: dict[str, Any]


def grasp_list(path: Path, stage: str = "label") -> list[Grasp]:
    """The grasps of a shard, or of every ``stage`` shard under a run folder: by shard, then
    by rank (label shards) or row."""
    from mgg.io.shards import read_shard

    if path.is_file():
        shards = [path]
    else:
        base = path / stage if (path / stage).is_dir() else path
        shards = sorted(p for p in base.rglob("*.h5") if not p.name.startswith("."))
    out: list[Grasp] = []
    for p in shards:
        s = read_shard(p)
        if path.is_dir() and s.stage != stage:
            continue
        n = s.num_grasps
        ranks = np.asarray(s.grasps["rank"]) if "rank" in s.grasps else np.arange(n)
        for i in np.argsort(ranks, kind="stable"):
            stored = {k: s.grasps[k][i] for k in ("status", "fall_time", "robustness")
                      if k in s.grasps}
            out.append(Grasp(p, int(i), int(ranks[i]), stored))
    if not out:
        raise MggError(f"{path}: no {stage} grasps to view; give a shard or a run folder with "
                       f"{stage}/ shards")
    return out


@dataclass
class ViewState:
    """What the browser panel asks for and what it shows, shared between the viewer thread
    (the panel) and the simulation loop (guarded by ``lock``)."""

    count: int
    current: int = 0
    request: int | None = None  # the grasp the panel asked for
    lines: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def ask(self, index: int) -> None:
        with self.lock:
            self.request = index % self.count

    def take(self) -> int | None:
        with self.lock:
            r, self.request = self.request, None
            return r


def _panel_plugin(state: ViewState) -> Any:
    """The viewer-side panel (an ImGui window in the browser)."""
    from mujoco.studio import messages, plugin
    from mujoco.studio.dear_imgui import dear_imgui as imgui

    def on_build_gui(self, _) -> None:
        imgui.Begin("mgg grasps")
        with state.lock:
            lines, current = list(state.lines), state.current
        if imgui.Button("< previous"):
            state.ask(current - 1)
        imgui.SameLine()
        if imgui.Button("next >"):
            state.ask(current + 1)
        changed, value = imgui.InputInt("grasp", current)
        if changed:
            state.ask(int(value))
        imgui.Separator()
        for line in lines:
            imgui.Text(line)
        imgui.End()

    # Studio finds a handler's message type from its annotation, which must be the class
    # itself (this module's annotations are strings)
    on_build_gui.__annotations__ = {"_": messages.BuildGuiEvent, "return": None}
    GraspPanel = type("GraspPanel", (plugin.ViewerPlugin,),
                      {"on_build_gui": messages.handler(on_build_gui)})
    return GraspPanel()


class GraspPlayer:
    """The simulation side: the recorded test of the current grasp, played in real time."""

    def __init__(self, grasps: list[Grasp], state: ViewState, cfg: str | None, after: float,
                 allow_mesh_change: bool):
        self.grasps, self.state, self.cfg, self.after = grasps, state, cfg, after
        self.allow = allow_mesh_change
        self.scenes: dict[Path, Any] = {}
        self.frames = np.zeros((1, 1))
        self.verdict = 0
        self.scene: Any = None
        self.pending: Any = None  # a scene recorded but not yet sent to the viewer

    def load(self, handle: Any, index: int) -> None:
        """Record grasp ``index``'s test and send its scene to the viewer."""
        self.prepare(index)
        self.publish(handle)

    def publish(self, handle: Any) -> None:
        """Send the current scene to the viewer if it is not the one shown."""
        import mujoco

        if self.pending is not None:
            self.scene, self.pending = self.pending, None
            self.data = mujoco.MjData(self.scene.model)
            handle.set_model(self.scene.model, data=self.data)

    def prepare(self, index: int) -> None:
        """Record grasp ``index``'s test (its scene is sent by :meth:`publish`)."""
        from mgg.api import record_test, shard_scene

        g = self.grasps[index]
        if g.shard not in self.scenes:
            s, scene = shard_scene(g.shard, self.cfg, allow_mesh_change=self.allow)
            self.scenes[g.shard] = (s, scene)
        s, scene = self.scenes[g.shard]
        mode = "transfer" if s.stage == "transfer" else "label"
        result, self.frames, self.verdict = record_test(scene, s.grasps["pose"][g.row],
                                                        s.grasps["joints"][g.row], mode, self.after)
        if scene is not self.scene:
            self.pending = scene
        dt = float(scene.model.opt.timestep)
        stored = ", ".join(f"{k} {_fmt(v)}" for k, v in g.stored.items())
        with self.state.lock:
            self.state.current = index
            self.state.lines = [
                f"grasp {index} (of 0..{len(self.grasps) - 1}): {s.gripper} / {s.object_id}",
                f"shard {g.shard.name} ({s.stage}), row {g.row}, rank {g.rank}",
                f"now: {result.status}, fall time {result.fall_time:.3f} s",
                f"stored: {stored}",
                f"start: {'open pose (transfer)' if mode == 'transfer' else 'planner joints'}; "
                f"verdict at {self.verdict * dt:.2f} s of simulation, then {self.after:.2f} s more",
            ]

    def show(self, k: int) -> None:
        import mujoco

        self.data.qpos[:] = self.frames[min(k, len(self.frames) - 1)]
        mujoco.mj_forward(self.scene.model, self.data)


def _fmt(v: Any) -> str:
    return f"{float(v):.3f}" if isinstance(v, (float, np.floating)) else str(v)


#: the interface ``mgg view`` serves on unless told otherwise: this machine only (MuJoCo's web
#: viewer has no authentication, and its page accepts model files dropped onto it)
DEFAULT_HOST = "127.0.0.1"


@contextlib.contextmanager
def _bound_to(host: str):
    """MuJoCo's web viewer binds every interface ("::") and has no setting for it: while this
    is active its listening socket is bound to ``host`` instead, and its banner says so."""
    from mujoco.studio import web_viewer
    from mujoco.studio.web import web_server

    bind, banner = web_server.bind_public_socket, web_viewer._print_url_banner
    web_server.bind_public_socket = lambda _host, port=0: bind(host, port)
    web_viewer._print_url_banner = lambda _host, port: banner(host, port)
    try:
        yield
    finally:
        web_server.bind_public_socket, web_viewer._print_url_banner = bind, banner


def _check_bindable(host: str, port: int) -> None:
    """One clear line, before the slow part, if ``host``:``port`` cannot be served on."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as e:
        raise MggError(f"cannot serve on --host {host} --port {port} ({e.strerror or e}); give an "
                       "address of this machine (127.0.0.1, or :: for every interface) and a free "
                       "port") from None


def serve(grasps: list[Grasp], port: int, cfg: str | None = None, after: float = 0.5,
          allow_mesh_change: bool = False, seconds: float | None = None,
          ready: threading.Event | None = None, stop: threading.Event | None = None,
          start: int = 0, state: ViewState | None = None,
          on_ready: Any = None, host: str = DEFAULT_HOST) -> None:
    """Serve the viewer on ``host``:``port`` until ``stop`` or ``seconds`` (then close it);
    ``ready`` is set and ``on_ready()`` called once the first grasp's scene is sent (a page
    loaded before that shows an empty scene); ``state`` is the panel's (made here when None)."""
    from mujoco.studio import launch_web, viewer_protocol

    state = state if state is not None else ViewState(len(grasps), current=start)
    config = viewer_protocol.ViewerConfig(gfx="web", http_port=port, title="mgg view")
    player = GraspPlayer(grasps, state, cfg, after, allow_mesh_change)
    player.prepare(start)  # the slow part, before the page is served
    # the viewer binds its socket in its own thread, some time after launch: the binding stays
    # redirected until it is closed
    with _bound_to(host):
        handle = launch_web.launch(config, plugins=[_panel_plugin(state)])
        try:
            player.publish(handle)
            if ready is not None:
                ready.set()
            if on_ready is not None:
                on_ready()
            dt = float(player.scene.model.opt.timestep)
            t0 = end = time.monotonic()
            end = t0 + seconds if seconds is not None else float("inf")
            while handle.is_running() and time.monotonic() < end and not (stop and stop.is_set()):
                ask = state.take()
                if ask is not None:
                    player.load(handle, ask)
                    t0 = time.monotonic()
                k = int((time.monotonic() - t0) / dt)
                if k >= len(player.frames) + int(1.0 / dt):  # a second's pause, then again
                    t0, k = time.monotonic(), 0
                player.show(k)
                handle.sync()
                time.sleep(1.0 / 60.0)
        finally:
            handle.close()


@click.command("view")
@click.argument("source", type=click.Path(exists=True, path_type=Path), metavar="RUN_OR_SHARD")
@click.option("--stage", default="label", type=click.Choice(["label", "transfer"]),
              help="Which shards of a run folder to step through.")
@click.option("--rank", "rank", type=int, default=None, help="Start at the grasp of this rank.")
@click.option("--port", type=int, default=8080, show_default=True,
              help="HTTP port of the viewer (http://localhost:PORT/).")
@click.option("--host", default=DEFAULT_HOST, show_default=True,
              help="Interface to serve on: this machine only by default (forward the port to "
                   "reach it from elsewhere); '::' or '0.0.0.0' serves every interface, to "
                   "anyone who can reach this machine (the viewer has no authentication).")
@click.option("--after", type=float, default=0.5, show_default=True,
              help="[s] how long each replay goes on past the verdict.")
@config_option("Config whose simulation settings to use (default: the one stored in each shard).")
@click.option("--allow-mesh-change", is_flag=True, default=False,
              help="View grasps even if an object's mesh differs from the shard's.")
def view_cmd(source: Path, stage: str, rank: int | None, port: int, host: str, after: float,
             config: str | None, allow_mesh_change: bool) -> None:
    """Step through the grasps of RUN_OR_SHARD in MuJoCo's viewer, in a browser.

    Each grasp's fall-off test is replayed step by step, as the labeller ran it, and a little
    past its verdict; a panel steps to the previous / next grasp or one by number and shows
    status, fall time and robustness. The page is served to this machine only (MuJoCo's web
    viewer has no authentication; --host widens it): from elsewhere forward the port,
    e.g. ssh -L 8080:localhost:8080 HOST. Ctrl-C stops it.

    Example: mgg view runs/quick/label/franka/mug.h5 --port 8080
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    if not 0.0 <= after <= 5.0:
        raise MggError(f"--after {after} is out of range; allowed: 0 to 5 s")
    if not 1 <= port <= 65535:
        raise MggError(f"--port {port} is not a TCP port; allowed: 1 to 65535")
    _check_bindable(host, port)
    grasps = grasp_list(source, stage)
    start = 0
    if rank is not None:
        hits = [i for i, g in enumerate(grasps) if g.rank == rank]
        if not hits:
            raise MggError(f"--rank {rank}: no grasp of that rank in {source}")
        start = hits[0]
    def announce() -> None:
        click.echo(f"mgg view: {len(grasps)} grasps of {source} at http://localhost:{port}/ "
                   "(Ctrl-C stops)")
        sys.stdout.flush()

    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        serve(grasps, port, config, after, allow_mesh_change, start=start, stop=stop,
              on_ready=announce, host=host)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    click.echo("mgg view: stopped", err=True)
