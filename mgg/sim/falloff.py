"""Entry points of the fall-off test kept for callers of one grasp or one batch.

The test itself is :mod:`mgg.sim.labeller` (the phase state machine) on a backend
(:mod:`mgg.sim.backend`); this module runs it for one grasp (:func:`simulate_grasp`, leaving
the final state in the caller's MjData, for pictures and checks) or a batch
(:func:`run_grasps`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mgg.sim.controller import Mode
from mgg.sim.labeller import (  # noqa: F401  (the statuses, importable from here too)
    FELL,
    HELD,
    NO_CONTACT,
    PARTIAL,
    PENETRATING,
    UNSTABLE,
    Labeller,
    default_jobs,
    label_batch,
)
from mgg.sim.results import GraspRow

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

    from mgg.config import DisturbanceConfig
    from mgg.sim.scene import Scene


#: a batch of grasps of one scene: :func:`mgg.sim.labeller.label_batch` (without
#: ``disturbance`` only the paper's fall-off test)
run_grasps = label_batch


def simulate_grasp(scene: Scene, data: mujoco.MjData, palm_pose_in_object: np.ndarray,
                   joints: np.ndarray | None = None, mode: Mode = "label",
                   disturbance: DisturbanceConfig | None = None) -> GraspRow:
    """One grasp's test; ``data`` holds the simulation's final state after (a few steps past
    the verdict, at most one chunk)."""
    import mujoco

    lab = Labeller(scene, mode, disturbance, "mujoco", jobs=1, batch=1)
    r = lab.run(np.asarray(palm_pose_in_object, dtype=float)[None],
                None if joints is None else np.asarray(joints, dtype=float)[None])
    be = getattr(lab, "be", None)
    if be is not None and hasattr(be, "load_into"):
        be.load_into(0, data)
    else:
        mujoco.mj_resetData(scene.model, data)
    return r.row(0)
