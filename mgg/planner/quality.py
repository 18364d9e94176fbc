"""Force-closure quality: the Ferrari-Canny L1 epsilon over linearised friction cones.

Each contact contributes the unit-normal-force wrenches along the edges of its friction cone
(a pyramid with ``edges`` sides, half-angle ``atan(mu)``); the grasp wrench space of the L1
metric is the convex hull of all of them. Epsilon is the distance from the origin to the
nearest facet of that hull (the smallest worst-case disturbance wrench the grasp resists
with unit total normal force), or -1 if the origin is not strictly inside (no force closure).
Torques are divided by the object's radius so that forces and torques are commensurable
(GraspIt! divides by the object's maximum radius in the same way).

With the compiled kernels (numba, the ``fast`` extra), :func:`batch_epsilon` finds the nearest
facet without the whole hull (:func:`mgg.planner.kernels.hull_epsilon`: a polytope inside the
hull expanded towards the origin's nearest facet, which also decides force closure): 0.7-1.1 ms
per grasp of 60-100 wrenches (Shadow, Allegro, human hand) against 14-21 ms for Qhull's joggled
hull, the same epsilon as Qhull's exact hull to 1e-15 (and as its joggled hull to 5e-10, the
joggle's own error). Without them (or for a set
whose expansion round-off made inconsistent), whether the origin is inside the hull at all
(force closure) is decided first, for many grasps at once, by one linear program per batch
(:func:`force_closure`, scipy's HiGHS): a fraction of a millisecond per grasp against several
for the hull. Only the grasps in force closure get their hull (Qhull, joggled input: same facets
to 1e-7, about half the time of exact merging).

The contacts are where the gripper's collision geometry touches the object (as GraspIt! finds
them by collision detection after closing), not the spec's virtual contacts: a finger link
touches the object where its geometry does, which for a capsule phalanx at an angle to a face
or a fingertip on an edge can be a centimetre from the nearest virtual contact.
:func:`spread_contacts` picks a few well-spread touching surface samples per geom.
"""

from __future__ import annotations

import logging

import numpy as np

from mgg.planner import kernels

log = logging.getLogger(__name__)

NO_FORCE_CLOSURE = -1.0
#: the nearest-facet expansion stops once no wrench is farther than this (relative to the
#: largest wrench coordinate) beyond the nearest facet: epsilon is then exact to it
HULL_TOL = 1e-11


def _tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (..., 3) orthogonal to unit normals n (..., 3) and to each other."""
    helper = np.where(np.abs(n[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def spread_contacts(points: np.ndarray, dist: np.ndarray, threshold: float,
                    k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``k`` well-spread touching samples of one geom in each of R grasps.

    points: (R, P, 3) surface samples of the geom [m]; dist: (R, P) their signed distance to
    the object [m]; a sample touches where dist <= threshold. The first pick is the closest
    sample, each next one the touching sample farthest from those picked (farthest-point
    selection), so a flat pad on a face gives the corners of its contact patch.
    Returns indices (R, k) into P and (R, k) bool, False where fewer samples touch.
    """
    dist = np.asarray(dist, dtype=float)
    r, p = dist.shape
    idx = np.zeros((r, k), dtype=np.int64)
    ok = np.zeros((r, k), dtype=bool)
    if r == 0 or p == 0:
        return idx, ok
    touch = dist <= threshold
    rows = np.arange(r)
    first = np.argmin(np.where(touch, dist, np.inf), axis=1)
    idx[:, 0], ok[:, 0] = first, touch[rows, first]
    near = np.linalg.norm(points - points[rows, first][:, None], axis=-1)  # (R, P)
    for j in range(1, k):
        score = np.where(touch, near, -1.0)
        nxt = np.argmax(score, axis=1)
        idx[:, j], ok[:, j] = nxt, score[rows, nxt] > 1e-6
        near = np.minimum(near, np.linalg.norm(points - points[rows, nxt][:, None], axis=-1))
    return idx, ok


def contact_wrenches(points: np.ndarray, normals: np.ndarray, center: np.ndarray,
                     torque_scale: float, mu: float = 0.5, edges: int = 8) -> np.ndarray:
    """The friction-cone edge wrenches of point contacts.

    points: (C, 3) contact points [m] on the object surface; normals: (C, 3) unit normals
    pointing INTO the object (the direction the gripper pushes); center: (3,) torque origin
    [m] (the object's centre of mass); torque_scale: [m] torques are divided by it.
    Returns (C * edges, 6) wrenches [force (N per N of normal force), torque / torque_scale].
    """
    points = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    t1, t2 = _tangent_basis(n)
    ang = 2.0 * np.pi * np.arange(edges) / edges
    # (C, E, 3): normal plus mu times a unit tangent, unit normal component
    f = (n[:, None, :] + mu * (np.cos(ang)[None, :, None] * t1[:, None, :]
                                + np.sin(ang)[None, :, None] * t2[:, None, :]))
    r = (points - np.asarray(center, dtype=float))[:, None, :]
    tau = np.cross(np.broadcast_to(r, f.shape), f) / float(torque_scale)
    return np.concatenate([f, tau], axis=-1).reshape(-1, 6)


#: grasps per linear program of :func:`force_closure` (HiGHS's time per grasp is lowest here)
LP_BATCH = 64
#: an LP margin (the smallest convex weight of a wrench) above this is force closure
_LP_TOL = 1e-9


def _spans(w: np.ndarray) -> bool:
    """Whether wrenches w (M, 6) affinely span the wrench space (else the origin is on no interior)."""
    return len(w) >= 7 and np.linalg.matrix_rank(np.hstack([w, np.ones((len(w), 1))]), tol=1e-9) == 7


def _closure_lp(sets: list[np.ndarray]) -> np.ndarray | None:
    """One LP for wrench sets that each affinely span R^6: (K,) margins, or None if HiGHS fails.

    For each set (M, 6): maximise s over convex weights lambda = s + mu_i (mu >= 0, sum = 1)
    with sum lambda_i w_i = 0. The origin is strictly inside the set's hull exactly when s > 0
    (every wrench has a positive weight). The sets share nothing, so maximising the sum of
    their s maximises each one.
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    nv = np.array([len(w) + 1 for w in sets])
    off = np.concatenate([[0], np.cumsum(nv)])
    rows, cols, vals = [], [], []
    for k, w in enumerate(sets):
        m, o, b = len(w), off[k], 7 * k
        rows += [np.repeat(b + np.arange(6), m), b + np.arange(6), np.full(m + 1, b + 6)]
        cols += [np.tile(o + np.arange(m), 6), np.full(6, o + m), o + np.arange(m + 1)]
        vals += [w.T.ravel(), w.sum(axis=0), np.r_[np.ones(m), float(m)]]
    a = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(7 * len(sets), off[-1]))
    s_idx = off[1:] - 1
    c = np.zeros(off[-1])
    c[s_idx] = -1.0
    lo = np.zeros(off[-1])
    lo[s_idx] = -np.inf
    res = linprog(c, A_eq=a, b_eq=np.tile(np.r_[np.zeros(6), 1.0], len(sets)),
                  bounds=np.stack([lo, np.full(off[-1], np.inf)], axis=1), method="highs")
    return res.x[s_idx] if res.status == 0 else None


def force_closure(wrench_sets: list[np.ndarray]) -> np.ndarray:
    """(K,) bool: whether the origin is strictly inside the hull of each wrench set (M_k, 6).

    Linear programs over batches of :data:`LP_BATCH` sets (:func:`_closure_lp`); a set that does
    not affinely span the wrench space has no closure; a batch HiGHS cannot solve is solved one
    set at a time.
    """
    out = np.zeros(len(wrench_sets), dtype=bool)
    todo = [i for i, w in enumerate(wrench_sets) if _spans(np.asarray(w, dtype=float))]
    for j in range(0, len(todo), LP_BATCH):
        idx = todo[j: j + LP_BATCH]
        margin = _closure_lp([np.asarray(wrench_sets[i], dtype=float) for i in idx])
        if margin is None:
            margin = np.array([m[0] if (m := _closure_lp([np.asarray(wrench_sets[i], dtype=float)]))
                               is not None else -1.0 for i in idx])
        out[idx] = margin > _LP_TOL
    return out


def epsilon_l1(wrenches: np.ndarray, joggle: bool = False) -> float:
    """Ferrari-Canny L1 epsilon of a set of wrenches (M, 6); -1 if the origin is outside their hull.

    joggle: Qhull's ``QJ`` (joggled input, about twice as fast; facets the same to ~1e-7)
    instead of its exact merging.
    """
    from scipy.spatial import ConvexHull, QhullError

    w = np.asarray(wrenches, dtype=float)
    if w.shape[0] < 7:
        return NO_FORCE_CLOSURE
    try:
        hull = ConvexHull(w, qhull_options="QJ" if joggle else None)
    except (QhullError, ValueError):  # flat (rank-deficient) wrench set: no force closure
        return NO_FORCE_CLOSURE
    # equations: [normal, offset] with normal . x + offset <= 0 inside; distance of 0 is -offset
    d = -hull.equations[:, -1]
    eps = float(d.min())
    return eps if eps > 1e-12 else NO_FORCE_CLOSURE


def grasp_epsilon(points: np.ndarray, normals: np.ndarray, center: np.ndarray, torque_scale: float,
                  mu: float = 0.5, edges: int = 8) -> float:
    """Epsilon of one grasp from its contacts (see :func:`contact_wrenches`); -1 without closure."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return NO_FORCE_CLOSURE
    return epsilon_l1(contact_wrenches(points, normals, center, torque_scale, mu, edges))


def batch_epsilon(points: np.ndarray, normals: np.ndarray, in_contact: np.ndarray,
                  center: np.ndarray, torque_scale: float, mu: float = 0.5,
                  edges: int = 8) -> np.ndarray:
    """Epsilon of many grasps.

    points, normals: (B, C, 3) contact points on the object [m] and unit normals into the
    object; in_contact: (B, C) bool, which contacts touch. Returns (B,) epsilon, -1 where a
    grasp has fewer than 3 touching contacts or no force closure. The wrenches of all grasps
    are built in one vectorised pass; with the compiled kernels each set's nearest facet is found
    by :func:`~mgg.planner.kernels.hull_epsilon`; otherwise (and for the sets it gives up on)
    force closure is decided by batched linear programs (:func:`force_closure`), and only the
    grasps in closure get their hull (Qhull, one at a time).
    """
    points = np.asarray(points, dtype=float)
    normals = np.asarray(normals, dtype=float)
    in_contact = np.asarray(in_contact, dtype=bool)
    b, c = in_contact.shape
    out = np.full(b, NO_FORCE_CLOSURE)
    if b == 0:
        return out
    w = contact_wrenches(points.reshape(-1, 3), normals.reshape(-1, 3), center, torque_scale,
                         mu, edges).reshape(b, c, edges, 6)
    rows = np.flatnonzero(in_contact.sum(axis=1) >= 3)
    sets = [w[i][in_contact[i]].reshape(-1, 6) for i in rows]
    if kernels.AVAILABLE and len(rows):
        first = np.concatenate([[0], np.cumsum([len(s) for s in sets])])
        val, status = kernels.hull_epsilons(np.concatenate(sets), first, HULL_TOL)
        ok = status == kernels.HULL_OK
        out[rows[ok]] = np.where(val[ok] > 1e-12, val[ok], NO_FORCE_CLOSURE)
        failed = np.flatnonzero(status == kernels.HULL_FAILED)
        if len(failed):
            log.debug("epsilon: %d of %d wrench sets by Qhull (round-off)", len(failed), len(rows))
        rows, sets = rows[failed], [sets[i] for i in failed]
    closed = force_closure(sets)
    for i, ws in zip(rows[closed], (s for s, c in zip(sets, closed, strict=True) if c), strict=True):
        out[i] = epsilon_l1(ws, joggle=True)
    return out
