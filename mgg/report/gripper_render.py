"""``mgg grippers show``: the open and the closed gripper side by side, palm frame drawn.

Rendered offscreen with ``mujoco.Renderer``. Headless machines need an OpenGL that works
without a display: ``MUJOCO_GL=egl`` (Mesa's EGL; set here when MuJoCo has not been
imported yet). The palm frame's axes are drawn as capsules added to the scene's user geoms:
X red, Y green, Z blue. The gripper is turned so that its palm +Z points up and +Y runs
across the picture.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import numpy as np

from mgg.grippers.model import Gripper
from mgg.report.png import caption, write_png

log = logging.getLogger(__name__)

AXIS_COLOURS = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0), (0.1, 0.3, 0.95, 1.0))


def _closed_qpos(gripper: Gripper) -> np.ndarray:
    """Joint values after 1 s of closing with no object (what closing really reaches)."""
    from mgg.sim.controller import closed_joints

    return closed_joints(gripper, 1.0)


def render_gripper_image(gripper: Gripper, width: int = 640, height: int = 480,
                         axis_length: float | None = None) -> np.ndarray:
    """(height, 2 * width, 3) uint8: the open gripper (left) and the closed one (right)."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    from mgg.transforms import mat_to_quat

    q_closed = _closed_qpos(gripper)
    spec = gripper.load_mjspec()
    T_base_in_palm = np.linalg.inv(gripper.T_palm_in_base)  # palm frame = world frame
    base = spec.body("base")
    base.pos = T_base_in_palm[:3, 3].tolist()
    base.quat = mat_to_quat(T_base_in_palm[:3, :3]).tolist()
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    model = spec.compile()
    data = mujoco.MjData(model)
    jq = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
                   for n in gripper.joint_names], dtype=int)
    extent = float(model.stat.extent)
    L = axis_length or max(0.25 * extent, 0.03)

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = model.stat.center
    cam.distance = 1.7 * extent
    cam.azimuth = 30.0  # looking mostly along +X: palm Y across the picture, Z up
    cam.elevation = -20.0

    views = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for q in (gripper.open_q(), q_closed):
            data.qpos[jq] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            scn = renderer.scene
            for axis in range(3):
                if scn.ngeom >= scn.maxgeom:
                    break
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                                    np.eye(3).ravel(), np.array(AXIS_COLOURS[axis], dtype=np.float32))
                tip = np.zeros(3)
                tip[axis] = L
                mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.04 * L, np.zeros(3), tip)
                scn.ngeom += 1
            views.append(renderer.render().copy())
    img = np.concatenate(views, axis=1)
    pad = max(4, height // 60)
    return caption(img, [(pad, pad, f"{gripper.name}: open", "top"),
                         (width + pad, pad, "closed (1 s of closing, no object)", "top"),
                         (pad, height - pad, "palm frame: X red, Y green, Z blue", "bottom")])


def render_gripper(gripper: Gripper, out: Path | str, width: int = 640, height: int = 480) -> Path:
    """Write the open/closed picture of ``gripper`` to the PNG file ``out``."""
    img = render_gripper_image(gripper, width=width, height=height)
    path = write_png(out, img)
    log.debug("wrote %s (%dx%d)", path, img.shape[1], img.shape[0])
    return path
