"""Removal of near-duplicate grasps (GraspIt!'s distance between hand poses).

Two palm poses are near-duplicates when ``max(|t_a - t_b| / radius, angle(R_a^T R_b) / (2 pi))``
is below a threshold: the translation relative to the object's radius and half the rotation
angle over pi, as GraspIt! compares states in its best lists.
"""

from __future__ import annotations

import numpy as np


def pose_distance(Ta: np.ndarray, Tb: np.ndarray, radius: float) -> np.ndarray:
    """GraspIt!'s pose distance between palm poses (..., 4, 4) (broadcast) for an object of ``radius`` [m]."""
    dt = np.linalg.norm(Ta[..., :3, 3] - Tb[..., :3, 3], axis=-1) / radius
    tr = np.einsum("...ij,...ij->...", Ta[..., :3, :3], Tb[..., :3, :3])  # trace(Ra^T Rb)
    ang = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
    return np.maximum(dt, ang / (2.0 * np.pi))


def near_any(palm_T: np.ndarray, kept_T: np.ndarray | None, radius: float,
             threshold: float) -> np.ndarray:
    """(N,) bool: palm poses (N, 4, 4) within ``threshold`` of any of ``kept_T`` (K, 4, 4)."""
    from scipy.spatial import cKDTree

    near = np.zeros(len(palm_T), dtype=bool)
    if kept_T is None or len(kept_T) == 0 or len(palm_T) == 0:
        return near
    tree = cKDTree(kept_T[:, :3, 3])
    for i, js in enumerate(tree.query_ball_point(palm_T[:, :3, 3], threshold * radius)):
        near[i] = bool(js) and bool((pose_distance(palm_T[i], kept_T[js], radius) < threshold).any())
    return near


def dedup(palm_T: np.ndarray, order: np.ndarray, radius: float, threshold: float,
          kept_T: np.ndarray | None = None) -> np.ndarray:
    """Indices of the grasps to keep, in ``order`` (best first), greedily.

    palm_T: (N, 4, 4) palm poses; order: (N,) a permutation, the preferred grasps first;
    kept_T: (K, 4, 4) poses kept earlier: a grasp near any of them is dropped too.
    Returns the kept indices in ``order``'s order.
    """
    from scipy.spatial import cKDTree

    n = len(palm_T)
    if n == 0 or threshold <= 0:
        return np.asarray(order, dtype=np.int64)[:n]
    pos = palm_T[:, :3, 3]
    r = threshold * radius
    alive = ~near_any(palm_T, kept_T, radius, threshold)
    tree = cKDTree(pos)
    pairs = tree.query_pairs(r, output_type="ndarray")
    if len(pairs):
        dup = pose_distance(palm_T[pairs[:, 0]], palm_T[pairs[:, 1]], radius) < threshold
        pairs = pairs[dup]
    rank = np.empty(n, dtype=np.int64)
    rank[np.asarray(order)] = np.arange(n)
    # neighbours of each grasp, as CSR
    if len(pairs):
        a = np.concatenate([pairs[:, 0], pairs[:, 1]])
        b = np.concatenate([pairs[:, 1], pairs[:, 0]])
        srt = np.argsort(a, kind="stable")
        a, b = a[srt], b[srt]
        starts = np.searchsorted(a, np.arange(n + 1))
    keep = []
    for i in np.asarray(order):
        if not alive[i]:
            continue
        keep.append(i)
        if len(pairs):
            nb = b[starts[i]:starts[i + 1]]
            alive[nb[rank[nb] > rank[i]]] = False
    return np.asarray(keep, dtype=np.int64)
