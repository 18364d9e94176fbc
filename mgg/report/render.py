"""Pictures of one grasp: where its test starts, and where it is a little after the verdict.

Rendered offscreen with ``mujoco.Renderer`` (on a machine without a display set
``MUJOCO_GL=egl``; done here when MuJoCo has not been imported yet), on a light background,
with a key light and a fill light, the gripper in light grey and the object in orange.
Gripper-object contact points are red dots and gravity is a blue arrow. Captions (matplotlib)
say what each side is: the start is the grasp's joints as the planner closed them (label) or
the open pose (transfer); the end is the state some tenths of a second past the verdict, so a
grasp that fell is seen falling.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

#: colours (RGBA) of the picture
GRIPPER_RGBA = (0.80, 0.83, 0.88, 0.6)  # translucent: the contacts behind a finger show
OBJECT_RGBA = (0.93, 0.55, 0.18, 1.0)
CONTACT_RGBA = (0.9, 0.05, 0.05, 1.0)
GRAVITY_RGBA = (0.15, 0.35, 0.95, 1.0)
BACKGROUND_TOP = np.array([236, 240, 245], dtype=float)
BACKGROUND_BOTTOM = np.array([196, 204, 214], dtype=float)


def _mujoco():
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def light_model(model: Any, width: int, height: int) -> None:
    """Lighting and offscreen size of a model for pictures (visual settings only: the physics
    is untouched): a bright headlight for fill, big enough offscreen buffers."""
    model.vis.headlight.ambient[:] = (0.35, 0.35, 0.35)
    model.vis.headlight.diffuse[:] = (0.55, 0.55, 0.55)
    model.vis.headlight.specular[:] = (0.15, 0.15, 0.15)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)


def background(rgb: np.ndarray, depth: np.ndarray, far: float) -> np.ndarray:
    """``rgb`` with the empty pixels (depth at the far plane) replaced by a light gradient."""
    h = rgb.shape[0]
    t = np.linspace(0.0, 1.0, h)[:, None, None]
    grad = (1 - t) * BACKGROUND_TOP + t * BACKGROUND_BOTTOM
    empty = (depth >= 0.999 * far)[..., None]
    return np.where(empty, grad, rgb).astype(np.uint8)


def render_view(renderer: Any, model: Any, data: Any, cam: Any, extra: Any = None) -> np.ndarray:
    """One lit picture of ``data``: ``extra(scene)`` may add user geoms (markers)."""
    renderer.update_scene(data, camera=cam)
    scn = renderer.scene
    if extra is not None:
        extra(scn)
    _add_key_light(scn, cam)
    rgb = renderer.render().copy()
    renderer.enable_depth_rendering()
    renderer.update_scene(data, camera=cam)
    if extra is not None:
        extra(renderer.scene)
    depth = renderer.render().copy()
    renderer.disable_depth_rendering()
    far = float(model.vis.map.zfar * model.stat.extent)
    return background(rgb, depth, far)


def _add_key_light(scn: Any, cam: Any) -> None:
    """A directional light from above and behind the camera's left shoulder."""
    if scn.nlight >= len(scn.lights):
        return
    light = scn.lights[scn.nlight]
    az, el = np.radians(cam.azimuth - 40.0), np.radians(-55.0)
    direction = -np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    light.dir[:] = -direction / np.linalg.norm(direction)
    light.pos[:] = np.asarray(cam.lookat) + 2.0 * direction
    light.type = _mujoco().mjtLightType.mjLIGHT_DIRECTIONAL
    light.headlight = 0
    light.castshadow = 0
    light.diffuse[:] = (0.6, 0.6, 0.6)
    light.ambient[:] = (0.0, 0.0, 0.0)
    light.specular[:] = (0.2, 0.2, 0.2)
    scn.nlight += 1


def add_sphere(scn: Any, pos: np.ndarray, radius: float, rgba) -> None:
    mujoco = _mujoco()
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]),
                        np.asarray(pos, dtype=float), np.eye(3).ravel(),
                        np.array(rgba, dtype=np.float32))
    scn.ngeom += 1


def add_arrow(scn: Any, start: np.ndarray, end: np.ndarray, width: float, rgba) -> None:
    mujoco = _mujoco()
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.array(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, width, np.asarray(start, dtype=float),
                         np.asarray(end, dtype=float))
    scn.ngeom += 1


def _colour_scene(scene: Any) -> None:
    """The gripper's geoms (visual ones too) light grey, the object's orange (visual
    settings only)."""
    m = scene.model
    obj = (m.geom_bodyid == scene.object_body) | np.asarray(scene.geom_object, dtype=bool)
    gripper = ~obj & (m.geom_bodyid != 0)
    m.geom_rgba[gripper] = GRIPPER_RGBA
    m.geom_rgba[obj] = OBJECT_RGBA
    m.geom_matid[:] = -1


def scale_length(radius: float) -> float:
    """[m] a round length (1, 2 or 5 times a power of ten) near the object's radius: the
    gravity arrow's length, the picture's scale."""
    target = max(radius, 1e-3)
    exp = np.floor(np.log10(target))
    for k in (5.0, 2.0, 1.0):
        if k * 10 ** exp <= target * 1.2:
            return float(k * 10 ** exp)
    return float(10 ** exp)


def _frame(scene: Any, data: Any) -> tuple[np.ndarray, float, float]:
    """(look-at point, distance, object radius) that keep the gripper and the object of the
    state in ``data`` in view."""
    m = scene.model
    pts = data.geom_xpos[scene.geom_gripper | scene.geom_object]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    radius = float(np.max(m.geom_rbound[scene.geom_object])) if scene.geom_object.any() else 0.05
    span = float(np.linalg.norm(hi - lo)) + 2 * radius
    return 0.5 * (lo + hi), 1.7 * span + 0.08, radius


def _caption_texts(replay: Any, w: int, h: int, scale: float) -> list[tuple[float, float, str, str]]:
    r, pad = replay.result, max(4, h // 60)
    if replay.mode == "transfer":
        start = "start: the open pose\n(transfer: every finger closes in the test)"
    else:
        start = "start: the planner's closed joints\n(object held by the weld, no gravity)"
    verdict = f"{r.status}" + (f" at {r.fall_time:.2f} s" if r.status == "fell" else "")
    if r.status == "penetrating":
        end = (f"end: {verdict}, not simulated\n(started {float(r.penetration) * 1000:.1f} mm "
               "inside the object)")
    else:
        end = f"end: {verdict}\nshown {replay.after_time:.2f} s past the verdict"
    stored = replay.stored
    if "fall_time" in stored:
        end += f"\nstored: {stored.get('status', '?')}, fall time {float(stored['fall_time']):.2f} s"
        if "robustness" in stored and float(stored["robustness"]) > 0:
            end += f", robustness {float(stored['robustness']):.1f} N"
    gravity = f"blue arrow: gravity, {scale * 100:g} cm long"
    return [(pad, pad, start, "top"), (w + 4 + pad, pad, end, "top"),
            (pad, h - pad, f"contacts (red): {len(replay.contacts_start)}\n{gravity}", "bottom"),
            (w + 4 + pad, h - pad, f"contacts (red): {len(replay.contacts_after)}", "bottom")]


def render_replay(replay: Any, size: tuple[int, int] = (480, 480)) -> np.ndarray:
    """(H, 2W + 4, 3) uint8: the grasp at its start (left) and ``replay.after_time`` past the
    verdict (right), captioned, for a :class:`mgg.api.Replay`."""
    from mgg.report.png import caption

    mujoco = _mujoco()
    w, h = size
    scene = replay.scene
    m = scene.model
    light_model(m, w, h)
    _colour_scene(scene)
    data = mujoco.MjData(m)
    last = replay.after[-1] if len(replay.after) else replay.end
    gravity = scene.gravity_direction()
    radius = float(np.max(m.geom_rbound[scene.geom_object])) if scene.geom_object.any() else 0.05
    scale = scale_length(radius)
    dot = max(0.004, 0.12 * radius)

    def markers(contacts: np.ndarray, obj_pos: np.ndarray):
        def add(scn):
            for p in contacts:
                add_sphere(scn, p, dot, CONTACT_RGBA)
            base = obj_pos + 1.5 * radius * _side(gravity) - 0.5 * scale * gravity
            add_arrow(scn, base, base + scale * gravity, 0.1 * scale, GRAVITY_RGBA)
        return add

    views = []
    renderer = mujoco.Renderer(m, height=h, width=w)
    try:
        for q, contacts in ((replay.start, replay.contacts_start), (last, replay.contacts_after)):
            data.qpos[:] = q
            mujoco.mj_forward(m, data)
            lookat, distance, _ = _frame(scene, data)  # each picture framed on its own state
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = lookat
            cam.distance = distance
            cam.azimuth, cam.elevation = 135.0, -20.0
            obj_pos = data.xpos[scene.object_body].copy()
            views.append(render_view(renderer, m, data, cam, markers(contacts, obj_pos)))
    finally:
        renderer.close()
    sep = np.full((h, 4, 3), 255, dtype=np.uint8)
    img = np.concatenate([views[0], sep, views[1]], axis=1)
    return caption(img, _caption_texts(replay, w, h, scale))


def _side(gravity: np.ndarray) -> np.ndarray:
    """A unit vector across gravity (where the arrow stands, beside the object)."""
    side = np.cross(gravity, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(gravity, [0.0, 1.0, 0.0])
    return side / np.linalg.norm(side)


def render_grasp(scene: Any, palm_pose_in_object: np.ndarray, joints: np.ndarray | None,
                 mode: str = "label", size: tuple[int, int] = (480, 480),
                 stored: dict[str, Any] | None = None) -> tuple[np.ndarray, Any]:
    """Re-simulate a grasp (:func:`mgg.api.replay_grasp`) and picture it
    (:func:`render_replay`); (image, :class:`mgg.sim.results.GraspRow`)."""
    from mgg.api import replay_grasp

    r = replay_grasp(scene, palm_pose_in_object, joints, mode)
    r.stored = dict(stored or {})
    return render_replay(r, size), r.result
