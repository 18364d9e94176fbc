"""A picture of a prepared object: the mesh on the left, its convex parts (one colour each) on
the right, rendered with MuJoCo's offscreen renderer (headless: ``MUJOCO_GL=egl``)."""

from __future__ import annotations

import logging
import os
from typing import TYPE_CHECKING

import numpy as np

from mgg.errors import MggError

if TYPE_CHECKING:
    from mgg.objects.prepare import PreparedObject


def _part_colour(i: int) -> list[float]:
    hue = (i * 0.618034) % 1.0  # golden-ratio hues: neighbours differ
    k = np.array([5.0, 3.0, 1.0])
    rgb = 1 - 0.65 * np.clip(np.minimum(np.abs((hue * 6 + k) % 6 - 3) - 1, 1), 0, 1)
    return [*rgb.tolist(), 1.0]


def render_object(obj: PreparedObject, width: int = 960, height: int = 480,
                  azimuth: float = 160.0, elevation: float = -25.0) -> np.ndarray:
    """(height, width, 3) uint8: the mesh (left) beside its convex parts (right)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's import chatter
    import mujoco

    half = width // 2
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = half
    spec.visual.global_.offheight = height
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    com = np.asarray(obj.mesh.bounds, float).mean(axis=0)
    # both copies at the same place, told apart by geom group (0: the mesh, 1: the parts), and
    # drawn one at a time with the same camera: the two halves show the same view
    body = spec.worldbody.add_body(name="object", pos=(-com).tolist())
    m = spec.add_mesh(name="mesh")
    m.uservert = np.asarray(obj.mesh.vertices, float).ravel().tolist()
    m.userface = np.asarray(obj.mesh.faces, np.int32).ravel().tolist()
    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="mesh", rgba=[0.8, 0.75, 0.7, 1],
                  contype=0, conaffinity=0, group=0)
    for i, p in enumerate(obj.parts):
        pm = spec.add_mesh(name=f"part{i}")
        pm.uservert = np.asarray(p.vertices, float).ravel().tolist()
        pm.userface = np.asarray(p.faces, np.int32).ravel().tolist()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"part{i}", rgba=_part_colour(i),
                      contype=0, conaffinity=0, group=1)
    spec.worldbody.add_light(pos=[0, 0, 2.0], dir=[0, 0, -1], diffuse=[0.5, 0.5, 0.5])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.0, 0.0, 0.0]
    cam.distance = 2.2 * float(obj.extents.max())
    cam.azimuth = azimuth
    cam.elevation = elevation
    try:
        renderer = mujoco.Renderer(model, height=height, width=half)
    except Exception as e:  # no GL context on this machine
        raise MggError(f"cannot open an offscreen renderer ({type(e).__name__}: {e}); "
                       "set MUJOCO_GL=egl (or osmesa) and check the GL libraries") from None
    halves = []
    try:
        for group in (0, 1):
            opt = mujoco.MjvOption()
            opt.geomgroup[:] = 0
            opt.geomgroup[group] = 1
            renderer.update_scene(data, camera=cam, scene_option=opt)
            halves.append(renderer.render().copy())
    finally:
        renderer.close()
    img = np.zeros((height, width, 3), dtype=np.uint8)
    img[:, :half], img[:, half:2 * half] = halves
    return img
