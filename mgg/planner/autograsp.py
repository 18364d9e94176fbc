"""Kinematic closing ("auto grasp"): close the fingers along their closing directions until contact.

Every driven joint moves from its planned value toward its closing target (the spec's
``close`` value) in ``steps`` equal increments; coupled joints follow their equalities. A joint
stops at the last value at which none of the collision geoms it moves penetrates the object
(the geoms it moves are found numerically from the kinematics, so couplings are included);
joints of other fingers keep closing, as in GraspIt!'s auto-grasp. The stopping value is then
refined by bisection between the last free and the first penetrating value.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: halvings of the interval between the last free and the first penetrating value of a joint
BISECTIONS = 4
#: penetration(geom_T (B, G, 4, 4), geom_mask (G,) bool) -> (B, G) depth [m, >= 0]
Penetration = Callable[[np.ndarray], np.ndarray]


def joint_dependence(kin) -> np.ndarray:
    """(G, D) bool: which driven joints move each collision geom (from finite differences of the FK)."""
    d = len(kin.driven_names)
    di = [kin.joint_names.index(n) for n in kin.driven_names]
    lo, hi = kin.lower[di], kin.upper[di]
    q0 = 0.5 * (lo + hi)
    qs = np.repeat(q0[None], d + 1, axis=0)
    for k in range(d):
        qs[k + 1, k] += 0.25 * (hi[k] - lo[k]) if hi[k] > lo[k] else 1e-3
    gT = kin.geom_T(kin.forward(kin.full_from_driven(qs)))
    moved = np.abs(gT[1:] - gT[:1]).reshape(d, gT.shape[1], -1).max(axis=2) > 1e-9  # (D, G)
    return moved.T


def autograsp(kin, penetration: Penetration, base_T: np.ndarray, q_driven: np.ndarray,
              q_close: np.ndarray, margin: float, steps: int = 16,
              dependence: np.ndarray | None = None,
              sweep: Penetration | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Close B grasps.

    base_T: (B, 4, 4) gripper base poses in the object frame; q_driven: (B, D) starting driven
    joint values; q_close: (D,) closing targets. Returns the closed driven values (B, D) and
    (B, D) bool, True where the joint stopped at contact (False: it reached its target).
    sweep: a cheaper penetration test for the closing increments (default ``penetration``);
    the bisection near contact always uses ``penetration``.
    """
    dep = joint_dependence(kin) if dependence is None else dependence  # (G, D)
    dep_f = dep.astype(float)
    start = np.array(q_driven, dtype=float, copy=True)
    b, d = start.shape
    target = np.broadcast_to(np.asarray(q_close, dtype=float), (b, d))
    cur = start.copy()
    hit = np.zeros((b, d), dtype=bool)
    hi = target.copy()  # first penetrating value of a joint that hit
    moving = np.abs(target - start) > 1e-12

    sweep = penetration if sweep is None else sweep

    def blocked(qd: np.ndarray, rows: np.ndarray, active: np.ndarray,
                test: Penetration = penetration) -> np.ndarray:
        """(R, D): joints that move a geom penetrating at qd; only geoms moved by ``active``
        (R, D) joints are tested (the others have not moved)."""
        fk = kin.forward(kin.full_from_driven(qd), base_T[rows])
        mask = dep[:, active.any(axis=0)].any(axis=1)
        bad = test(kin.geom_T(fk), mask) > margin  # (R, G)
        return (bad.astype(float) @ dep_f) > 0

    for s in range(1, steps + 1):
        rows = np.flatnonzero(moving.any(axis=1))
        if len(rows) == 0:
            break
        mv = moving[rows]
        trial = np.where(mv, start[rows] + (target[rows] - start[rows]) * (s / steps), cur[rows])
        stop = blocked(trial, rows, mv, sweep) & mv
        new = np.where(stop, cur[rows], trial)
        # a joint that advanced next to one that stopped: check the mixed posture again
        mixed = stop.any(axis=1) & (mv & ~stop).any(axis=1)
        if mixed.any():
            mr = np.flatnonzero(mixed)
            again = blocked(new[mr], rows[mr], mv[mr], sweep) & (mv[mr] & ~stop[mr])
            new[mr] = np.where(again, cur[rows[mr]], new[mr])
            stop[mr] |= again
        hi_r = hi[rows]
        hi_r[stop] = trial[stop]
        hi[rows] = hi_r
        h = hit[rows]
        h |= stop
        hit[rows] = h
        cur[rows] = new
        mv &= ~stop
        moving[rows] = mv
    reset = np.zeros(b, dtype=bool)  # grasps with a joint bisected from its planned value
    if sweep is not penetration:
        reset = _recheck(blocked, start, cur, hi, hit)
    extra = int(np.ceil(np.log2(max(steps, 1)))) if reset.any() else 0
    # bisection between the last free value (cur) and the first penetrating one (hi)
    for it in range(extra + BISECTIONS):
        rows = np.flatnonzero(hit.any(axis=1) & (reset | (it >= extra)))
        if len(rows) == 0:
            continue
        hr = hit[rows]
        mid = np.where(hr, 0.5 * (cur[rows] + hi[rows]), cur[rows])
        bad = blocked(mid, rows, hr) & hr
        c, h = cur[rows], hi[rows]
        h[bad] = mid[bad]
        ok = hr & ~bad
        c[ok] = mid[ok]
        cur[rows], hi[rows] = c, h
    return cur, hit


def _recheck(blocked, start: np.ndarray, cur: np.ndarray, hi: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """One exact test where a cheaper sweep stopped: a joint it let through into the object is
    bisected again from its planned value (cur, hi and hit (B, D) are updated in place).
    Returns (B,) bool, the grasps with such a joint: they get as many more halvings as the sweep
    had increments, for the same resolution as a joint the sweep stopped."""
    reset = np.zeros(len(cur), dtype=bool)
    rows = np.flatnonzero(np.any(np.abs(cur - start) > 1e-12, axis=1))
    if len(rows) == 0:
        return reset
    act = np.abs(cur[rows] - start[rows]) > 1e-12
    bad = blocked(cur[rows], rows, act) & act
    if bad.any():
        c, h, hh, s0 = cur[rows], hi[rows], hit[rows], start[rows]
        h[bad], c[bad], hh[bad] = c[bad], s0[bad], True
        cur[rows], hi[rows], hit[rows] = c, h, hh
        reset[rows] = bad.any(axis=1)
    return reset
