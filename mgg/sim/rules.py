"""Outcome rules of the labeller, as functions over a batch of per-step traces.

Each takes arrays of shape (n, K, ...) (n grasps, K steps of a chunk) and returns a boolean
or count per grasp and step, or the first step where something happens; the labeller
combines them. Working on every step, never on a sample of them, is what keeps labels
independent of the chunk length.
"""

from __future__ import annotations

import numpy as np

NEVER = -1  # first_true's answer when a row has no True


def first_true(mask: np.ndarray) -> np.ndarray:
    """(n,) index of the first True of each row of ``mask`` (n, K), :data:`NEVER` if none."""
    idx = np.argmax(mask, axis=1)
    return np.where(mask[np.arange(len(mask)), idx], idx, NEVER)


def runs(mask: np.ndarray, carry: np.ndarray) -> np.ndarray:
    """(n, K) length of the run of True ending at each step; ``carry`` (n,) is the run length
    at the end of the previous chunk."""
    n, k = mask.shape
    steps = np.broadcast_to(np.arange(k), (n, k))
    last_false = np.maximum.accumulate(np.where(mask, -1, steps), axis=1)
    return np.where(last_false >= 0, steps - last_false, steps + 1 + carry[:, None]) * mask


def links_touching(sensordata: np.ndarray, link_sensor: np.ndarray) -> np.ndarray:
    """(n, K) number of contact links touching the object (per-link contact sensors)."""
    return np.count_nonzero(sensordata[:, :, link_sensor] > 0, axis=2)


def touching(sensordata: np.ndarray, gripper_sensor: int) -> np.ndarray:
    """(n, K) any gripper geom touches the object."""
    return sensordata[:, :, gripper_sensor] > 0


def moved(pos: np.ndarray, pos0: np.ndarray, limit: float) -> np.ndarray:
    """(n, K) object moved more than ``limit`` [m] from ``pos0`` (n, 3)."""
    d = pos - pos0[:, None, :]
    return np.einsum("nki,nki->nk", d, d) > limit * limit


def turned(quat: np.ndarray, quat0: np.ndarray, angle: float) -> np.ndarray:
    """(n, K) object turned more than ``angle`` [rad] from ``quat0`` (n, 4)."""
    c = np.abs(np.einsum("nki,ni->nk", quat, quat0))
    return c < np.cos(angle / 2.0)


def slip_measure(pos: np.ndarray, quat: np.ndarray, pos0: np.ndarray, quat0: np.ndarray,
                 distance: float, angle: float) -> np.ndarray:
    """(n, K) how far the object is toward a slip: the larger of its distance from ``pos0``
    over ``distance`` [m] and its turn from ``quat0`` over ``angle`` [rad]; >= 1 is a slip
    (:func:`moved` or :func:`turned`)."""
    d = pos - pos0[:, None, :]
    c = np.clip(np.abs(np.einsum("nki,ni->nk", quat, quat0)), 0.0, 1.0)
    return np.maximum(np.sqrt(np.einsum("nki,nki->nk", d, d)) / distance,
                      2.0 * np.arccos(c) / angle)


def rotation_vector(quat: np.ndarray, quat0: np.ndarray) -> np.ndarray:
    """(n, K, 3) rotation vector [rad] that turns ``quat0`` (n, 4) into ``quat`` (n, K, 4)
    (MuJoCo's w, x, y, z order); its norm is the turn :func:`turned` compares."""
    from mgg.transforms import quat_multiply

    r = quat_multiply(quat0[:, None] * np.array([1.0, -1.0, -1.0, -1.0]), quat)  # conj(q0) q
    rw, rv = r[..., :1], r[..., 1:]
    rv = np.where(rw < 0, -rv, rv)
    s = np.linalg.norm(rv, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, np.abs(rw))
    return np.where(s > 0, rv * (angle / np.where(s > 0, s, 1.0)), 0.0)


def steady(x: np.ndarray, window: int, band: np.ndarray) -> np.ndarray:
    """(..., m - window + 1) for each window of ``window`` consecutive rows of ``x`` (..., m,
    D), in order of its last row: every column stayed within its ``band`` (D,) (max - min <
    band)."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    # running extremes over the rows [i - window + 1, i], O(m D) whatever the window
    origin = (window - 1) // 2  # scipy: a positive origin moves the window back
    hi = maximum_filter1d(x, window, axis=-2, origin=origin)[..., window - 1:, :]
    lo = minimum_filter1d(x, window, axis=-2, origin=origin)[..., window - 1:, :]
    return np.all(hi - lo < band, axis=-1)


def crossing(before: float, after: float) -> float:
    """Where between two steps (0: the earlier, 1: the later) a quantity linear between them,
    ``before`` < 1 <= ``after``, reaches 1."""
    if not before < 1.0 <= after:
        return 1.0
    return float((1.0 - before) / (after - before))


def exploding(qvel: np.ndarray, object_dof: int, max_speed: float) -> np.ndarray:
    """(n, K) a non-finite velocity, an object faster than ``max_speed`` [m/s] or any speed
    above 10 x that (joints, spin). NaN compares False, so "not <" catches it."""
    v = qvel[:, :, object_dof:object_dof + 3]
    obj = ~(np.einsum("nki,nki->nk", v, v) < max_speed ** 2)
    everything = ~(np.einsum("nki,nki->nk", qvel, qvel) < (10.0 * max_speed) ** 2)
    return obj | everything


def at_rest(qvel: np.ndarray, object_dof: int, gripper_dofs: slice, speed: float,
            joint_speed: float) -> np.ndarray:
    """(n, K) the object moves and turns slower than ``speed`` ([m/s], [rad/s]) and every
    gripper joint slower than ``joint_speed`` [m/s or rad/s]."""
    v = np.abs(qvel[:, :, object_dof:object_dof + 6]).max(axis=2)
    g = np.abs(qvel[:, :, gripper_dofs])
    g = g.max(axis=2) if g.shape[2] else np.zeros(v.shape)
    return (v < speed) & (g < joint_speed)


def stalled(qvel: np.ndarray, gripper_dofs: slice, speed: float) -> np.ndarray:
    """(n, K) every gripper joint slower than ``speed``."""
    g = np.abs(qvel[:, :, gripper_dofs])
    return g.max(axis=2) < speed if g.shape[2] else np.ones(qvel.shape[:2], dtype=bool)
