"""The grasp planner: annealing rounds, auto-grasp, exact legality, quality and de-duplication.

One round runs ``cfg.chains`` annealing chains at once, each started from its own pose
facing the object (a random surface point, the palm at a random standoff along the normal,
a random turn about the palm normal, the fingers open). The best legal states of each chain
are polished by a short local descent (finite-difference steepest descent of the same energy),
their fingers opened where they rest inside the convex parts, and closed kinematically until
contact, checked exactly against the object's convex parts (the
geometry MuJoCo simulates), scored (energy terms) and de-duplicated against everything kept
so far; the kept ones get their epsilon from where their geometry touches the object. Rounds repeat until ``num_candidates`` grasps are kept.
A two-finger gripper's round closes as well grasps across surface pairs that are not annealed
(``GraspPlanner.pair_grasps``: chosen by a predicted closing, and not near a grasp kept before).

Everything random comes from the ``numpy.random.Generator`` passed in, so a seed fixes the
result exactly.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from mgg.config import PlannerConfig
from mgg.planner import kernels
from mgg.planner.annealing import Schedule, anneal, descend
from mgg.planner.autograsp import autograsp, joint_dependence
from mgg.planner.candidates import Candidates
from mgg.planner.dedup import dedup, near_any
from mgg.planner.energy import ContactEnergy, EnergyResult, is_legal
from mgg.planner.field import GridDistance, sdf_penetration
from mgg.planner.mujoco_check import MujocoCheck
from mgg.planner.parts import ConvexParts
from mgg.planner.quality import HULL_TOL, batch_epsilon, spread_contacts
from mgg.planner.samples import GripperSamples
from mgg.planner.search import facing_poses, make_space, sample_surface
from mgg.transforms import invert, mat_to_pose, pose_to_mat, transform_points

if TYPE_CHECKING:
    from mgg.grippers.kinematics import Kinematics
    from mgg.grippers.model import Gripper
    from mgg.objects.prepare import PreparedObject

log = logging.getLogger(__name__)

#: spacing [m] of the surface samples on the gripper's collision primitives: exact test
SAMPLE_SPACING = 0.003
#: coarser samples for the annealer's distance-field test (the exact test has the last word)
COARSE_SPACING, COARSE_MAX_POINTS = 0.007, 40
#: fingers stop closing at this fraction of the collision margin (sampled penetration), so the
#: exact check against the margin has room for the samples' error
AUTOGRASP_MARGIN = 0.4
#: touching points per collision geom that the epsilon metric uses (spread over its patch;
#: three resist a torque about the patch normal; Qhull's time grows fast with more)
CONTACTS_PER_GEOM = 3
#: surface pairs of two-finger grippers: the distance field is marched in steps of PAIR_STEP
#: [m]; a pair is used where the object is PAIR_CLEARANCE [m] thinner than the opening
PAIR_STEP, PAIR_CLEARANCE = 0.002, 0.004
#: approach directions tried per surface pair (the one with the palm farthest outside is used)
PAIR_APPROACHES = 6
#: surface-pair grasps of two-finger grippers (:meth:`GraspPlanner.pair_grasps`): poses tried
#: per surface pair (random approach across the pair and depth along the pads), the closing
#: fractions tabulated for the predicted closing, the gap [m] beyond the pair's thickness the
#: predicted closing is bisected from, and its halvings
PAIR_VARIANTS, PAIR_TABLE, PAIR_OPEN_GAP, PAIR_BISECTIONS = 48, 65, 0.010, 4
#: the share of a round's surface-pair grasps used, those of lowest predicted energy
PAIR_KEEP = 0.5
#: free variants per surface pair whose closing is predicted (the first ones drawn)
PAIR_CLOSINGS = 16
#: why closed states were not kept (counts in the plan's stats, and so in the shard's attributes)
REJECTIONS = ("rejected_penetrating", "rejected_no_touch", "rejected_mujoco", "rejected_one_finger",
              "rejected_duplicate")
#: what each rejection means, for the log of a pair that falls short
REJECTION_REASONS = {
    "rejected_penetrating": "penetrating: the closed grasp is inside the convex parts deeper "
                            "than planner.collision_margin",
    "rejected_no_touch": "no touch: the fingers closed without touching the object",
    "rejected_mujoco": "MuJoCo: MuJoCo's collision detection finds the closed grasp deeper "
                       "than planner.collision_margin",
    "rejected_one_finger": "one finger: only one finger's virtual contacts within "
                           "planner.contact_threshold (a two-finger grasp needs both)",
    "rejected_duplicate": "duplicates: the new grasps are near-duplicates of kept ones "
                          "(planner.dedup_threshold)"}
#: the automatic round limit: rounds go on past the usual number while the last YIELD_ROUNDS
#: rounds still add MIN_YIELD new candidates per chain (their mean: one poor round does not
#: stop a pair that still finds grasps), up to EXTRA_ROUNDS times that number
MIN_YIELD, EXTRA_ROUNDS, YIELD_ROUNDS = 0.02, 4, 3
#: how many times a planned pose that penetrates the convex parts is moved back before closing
BACKOFF_EXACT = 2
#: halvings of the opening fraction of a planned posture's penetrating fingers (open_to_legal)
OPEN_BISECTIONS = 4
#: iterations of the local descent of each annealed state before closing (0: none), and its
#: first step length in units of the variables' max jumps (annealing.descend)
DESCENT_ITERATIONS, DESCENT_STEP = 5, 0.02
#: a state's descent stops once a step lowers its energy by this little or less
DESCENT_TOL = 0.5
#: halvings of the closing path of a grasp MuJoCo refuses (_ease)
EASE_BISECTIONS = 4
#: the first round's guess of new candidates per chain, per state a chain gives
YIELD_GUESS = 0.8
#: how many times an illegal starting pose is pushed back along the surface normal
_BACKOFF_TRIES = 6


class GraspPlanner:
    """The planner for one gripper and one object.

    gripper: the gripper; obj: the prepared object (its mesh, convex parts, distance field,
    centre of mass and radius); cfg: the planner section of the run config.
    """

    def __init__(self, gripper: Gripper, obj: PreparedObject, cfg: PlannerConfig,
                 kin: Kinematics | None = None):
        from mgg.grippers.kinematics import Kinematics

        self.gripper = gripper
        self.obj = obj
        self.cfg = cfg
        self.kin = kin if kin is not None else Kinematics(gripper)
        self.samples = GripperSamples.from_kinematics(self.kin, SAMPLE_SPACING)
        self.coarse = GripperSamples.from_kinematics(self.kin, COARSE_SPACING, COARSE_MAX_POINTS)
        self.vertices = np.asarray(obj.mesh.vertices, dtype=float)
        self.faces = np.asarray(obj.mesh.faces)
        self._grid = GridDistance(obj.sdf)
        # an object without convex parts is tested against its mesh's hull (MuJoCo has no parts)
        parts = [p.vertices for p in obj.parts] or [self.vertices]
        self.parts = ConvexParts(parts, SAMPLE_SPACING, distance=self._grid)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.com = np.asarray(obj.com, dtype=float)
        self.radius = float(obj.radius or np.linalg.norm(hi - lo) / 2)
        self.energy = ContactEnergy.from_config(cfg)
        self.schedule = Schedule.from_config(cfg)
        self.dependence = joint_dependence(self.kin)
        di = [self.kin.joint_names.index(n) for n in self.kin.driven_names]
        self._driven_idx = di
        self.q_open = np.asarray(gripper.open_q(), dtype=float)
        self.q_close = np.asarray(gripper.close_q(), dtype=float)[di]
        self._q_open_d = self.q_open[di]
        self._closing = np.abs(self.q_close - self._q_open_d) > 1e-12  # (D,) joints that close
        self.reach, self.finger_length = self._reach()
        self._fingers = self._finger_groups()
        self._jaw = self._jaw_geometry()
        self._gap = self._gap_table()
        # MuJoCo's collision detection on the convex parts has the last word
        self.mujoco_check = MujocoCheck(gripper, obj) if obj.parts else None
        self.space = make_space(self.kin, self.center, 0.5 * (hi - lo), self.reach,
                                cfg.max_jump_translation)

    # -------------------------------------------------------------------- geometry helpers

    def _reach(self) -> tuple[float, float]:
        """How far the open gripper's geometry extends from the palm [m], overall and along +Z."""
        fk = self.kin.forward(self.q_open[None])
        gT = self.kin.geom_T(fk)[0]
        T_base_in_palm = invert(self.gripper.T_palm_in_base)
        pts = np.concatenate([transform_points(gT[k], g.points) for k, g in enumerate(self.samples.geoms)])
        pts = transform_points(T_base_in_palm, pts)
        reach = float(np.linalg.norm(pts, axis=1).max())
        return reach, max(float(pts[:, 2].max()), 0.01)

    def sdf_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) [m] of points (N, 3) in the object frame, positive outside."""
        return self._grid(points)

    def sdf_query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) [m] and unit outward normal (N, 3) of points (N, 3)."""
        return self._grid.query(points)

    def forward(self, base_T: np.ndarray, q_driven: np.ndarray):
        return self.kin.forward(self.kin.full_from_driven(q_driven), base_T)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the planner's kernels before a timed plan: one
        legality test, exact test and field query of the open gripper at the object's centre.
        Touches no random state; a no-op cost without numba."""
        T = np.eye(4)[None]
        T[0, :3, 3] = self.center
        qd = self.q_open[self._driven_idx][None]
        self.evaluate(self.space.encode(T, qd))
        self.exact_penetration(self.kin.geom_T(self.forward(T, qd)))
        self.sdf_query(self.center[None])
        if kernels.AVAILABLE:  # epsilon's nearest facet, on the cross-polytope of the axes
            kernels.hull_epsilons(np.vstack([np.eye(6), -np.eye(6)]), np.array([0, 12]), HULL_TOL)

    # -------------------------------------------------------------------- energy, legality

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Energy (B,) and legality (B,) of search states x (B, V) (distance-field test).

        The energy of an illegal state is never used (the annealer takes legal neighbours
        only), so it is computed for the legal ones alone; the others get +inf."""
        fk = self.forward(self.space.base_T(x), self.space.driven(x))
        margin = self.cfg.collision_margin
        pen = sdf_penetration(self.coarse, self.kin.geom_T(fk), self._grid,
                              bound=(self.parts.center, self.parts.radius), stop=margin)
        legal = is_legal(pen, margin)
        total = np.full(len(legal), np.inf)
        if legal.any():
            pts, nrm = self.kin.contacts_of(fk.body_T[legal])
            total[legal] = self.energy(pts, nrm, self.sdf_query).total
        return total, legal

    def energy_of(self, x: np.ndarray) -> np.ndarray:
        """Energy (B,) of search states x (B, V), legal or not (the descent's differences)."""
        fk = self.forward(self.space.base_T(x), self.space.driven(x))
        pts, nrm = self.kin.contacts(fk)
        return self.energy(pts, nrm, self.sdf_query).total

    def exact_penetration(self, geom_T: np.ndarray, geom_mask: np.ndarray | None = None) -> np.ndarray:
        """(B, G) penetration [m] into the convex parts, both ways."""
        return self.parts.penetration(self.samples, geom_T, geom_mask=geom_mask)

    def sweep_penetration(self, geom_T: np.ndarray, geom_mask: np.ndarray | None = None) -> np.ndarray:
        """(B, G) penetration [m] of the gripper's surface samples into the object's distance
        field, for the closing increments (the exact test decides near contact)."""
        return sdf_penetration(self.samples, geom_T, self._grid,
                               bound=(self.parts.center, self.parts.radius), geom_mask=geom_mask)

    # -------------------------------------------------------------------- starting states

    def initial_states(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n states facing random surface points, fingers open, pushed back until legal.

        A two-finger gripper starts from surface pairs where it can (:meth:`_pair_poses`): the
        jaws straddle the object across a random surface point and the point the inward normal
        leaves the object by, if that is within the opening; random starts rarely do.
        """
        pts, nrm = sample_surface(self.vertices, self.faces, n, rng)
        standoff = self.finger_length * rng.uniform(0.25, 1.0, n)
        spin = rng.uniform(-np.pi, np.pi, n)
        poses = facing_poses(pts, nrm, standoff, spin)
        back = poses[:, :3, 2].copy()  # unit vectors the pose is pushed back against
        if self._jaw is not None:
            paired, T = self._pair_poses(pts, nrm, rng)
            poses[paired], back[paired] = T, T[:, :3, 2]
        qd = np.broadcast_to(self.q_open[self._driven_idx], (n, len(self._driven_idx)))
        shift = np.zeros(n)
        for _ in range(_BACKOFF_TRIES):
            P = poses.copy()
            P[:, :3, 3] -= shift[:, None] * back
            x = self.space.encode(P, qd)
            _, legal = self.evaluate(x)
            if legal.all():
                break
            shift = np.where(legal, shift, shift + 0.25 * self.finger_length)
        return x

    def back_off(self, base: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Gripper base poses (B, 4, 4) moved back along the palm's approach axis where the
        planned posture penetrates the convex parts (the annealer tests the mesh's distance
        field; a part can stand out of a noisy mesh by a millimetre or more), by that depth plus
        the margin, up to ``BACKOFF_EXACT`` times."""
        base = base.copy()
        margin = self.cfg.collision_margin
        rows = np.arange(len(base))
        for _ in range(BACKOFF_EXACT):
            if len(rows) == 0:
                break
            pen = self.exact_penetration(self.kin.geom_T(self.forward(base[rows], qd[rows]))).max(axis=1)
            bad = pen > AUTOGRASP_MARGIN * margin
            rows, pen = rows[bad], pen[bad]
            z = (base[rows] @ self.gripper.T_palm_in_base)[:, :3, 2]
            base[rows, :3, 3] -= (pen + margin)[:, None] * z
        return base

    def open_to_legal(self, base: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Driven joints (B, D) of planned postures whose fingers penetrate the convex parts,
        opened just enough to be free: the joints that move a penetrating geom (and close when
        grasping) go part of the way back to their open values, the least fraction found by
        ``OPEN_BISECTIONS`` halvings (GraspIt!'s auto-open, as far as needed). The annealer's
        coarse test lets a finger rest a few millimetres inside a part; closed from there it
        could not move and the grasp was lost. Rows still penetrating when fully open (or
        penetrating with the palm) are left as they are."""
        margin = AUTOGRASP_MARGIN * self.cfg.collision_margin
        pen = self.exact_penetration(self.kin.geom_T(self.forward(base, qd)))
        bad_geom = pen > margin
        joints = ((bad_geom.astype(float) @ self.dependence.astype(float)) > 0) & self._closing
        rows = np.flatnonzero(joints.any(axis=1))
        if len(rows) == 0:
            return qd
        J = joints[rows]
        start, q_open = qd[rows], np.broadcast_to(self._q_open_d, (len(rows), qd.shape[1]))
        geoms = (J.astype(float) @ self.dependence.T.astype(float)) > 0  # (R, G) geoms they move

        def penetrates(f: np.ndarray, r: np.ndarray) -> np.ndarray:
            q = np.where(J[r], start[r] + f[:, None] * (q_open[r] - start[r]), start[r])
            p = self.exact_penetration(self.kin.geom_T(self.forward(base[rows[r]], q)))
            return (np.where(geoms[r], p, 0.0) > margin).any(axis=1)

        r = np.arange(len(rows))
        r = r[~penetrates(np.ones(len(r)), r)]  # free when fully open
        lo, hi = np.zeros(len(r)), np.ones(len(r))
        for _ in range(OPEN_BISECTIONS):
            mid = 0.5 * (lo + hi)
            bad = penetrates(mid, r)
            lo, hi = np.where(bad, mid, lo), np.where(bad, hi, mid)
        qd = qd.copy()
        qd[rows[r]] = np.where(J[r], start[r] + hi[:, None] * (q_open[r] - start[r]), start[r])
        return qd

    def _ease(self, base: np.ndarray, start: np.ndarray, closed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed grasps that MuJoCo finds deeper than the margin, eased back: the driven joints
        (B, D) go back along the closing path (from ``start`` to ``closed``) to the largest
        fraction MuJoCo accepts, found by ``EASE_BISECTIONS`` halvings. The exact test samples a
        large flat pad (an H5 or a Franka pad) coarsely, and where a part's ridge meets a pad
        MuJoCo's depth is the separating distance, larger than any sample's depth: such grasps
        stopped a few tenths of a millimetre too late. Returns the joints and MuJoCo's depth
        (B,) there (still above the margin where even ``start`` is refused)."""
        margin = self.cfg.collision_margin
        lo, hi = np.zeros(len(base)), np.ones(len(base))
        for _ in range(EASE_BISECTIONS):
            mid = 0.5 * (lo + hi)
            q = start + mid[:, None] * (closed - start)
            bad = self.mujoco_check.penetration(self.kin.full_from_driven(q), base) > margin
            lo, hi = np.where(bad, lo, mid), np.where(bad, mid, hi)
        q = start + lo[:, None] * (closed - start)
        return q, self.mujoco_check.penetration(self.kin.full_from_driven(q), base)

    def _jaw_geometry(self) -> tuple[np.ndarray, float, np.ndarray] | None:
        """Two-finger grippers: the closing axis (3,) (unit, from the first finger's pads to the
        second's), the opening between the pads [m] and the point between them (3,), in the
        palm frame at the open posture; None for other grippers."""
        if self._fingers is None:
            return None
        pts, _ = self.kin.contacts(self.kin.forward(self.q_open[None]))
        p = transform_points(invert(self.gripper.T_palm_in_base), pts[0])
        a, b = p[self._fingers[0]].mean(axis=0), p[self._fingers[1]].mean(axis=0)
        axis = b - a
        axis[2] = 0.0  # parallel jaws close across the approach axis
        width = float(np.linalg.norm(axis))
        if width < 1e-3:
            return None
        return axis / width, width, 0.5 * (a + b)

    def _gap_table(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Two-finger grippers: the gap [m] between the pads along the closing axis (T,) at
        closing fractions (T,) from the open to the closed posture (all driven joints moved
        together), decreasing; None for other grippers or where the gap does not shrink
        monotonically."""
        if self._jaw is None:
            return None
        axis = self._jaw[0]
        s = np.linspace(0.0, 1.0, PAIR_TABLE)
        q = self._q_open_d + s[:, None] * (self.q_close - self._q_open_d)
        pts, _ = self.kin.contacts(self.kin.forward(self.kin.full_from_driven(q)))
        T = invert(self.gripper.T_palm_in_base)
        p = pts @ T[:3, :3].T + T[:3, 3]
        gap = (p[:, self._fingers[1]].mean(axis=1) - p[:, self._fingers[0]].mean(axis=1)) @ axis
        if not np.all(np.diff(gap) < 0):
            return None
        # depths along the approach axis of the pads' virtual contacts, open
        pads = p[0, np.concatenate(self._fingers), 2]
        self._pad_span = float(pads.min()), float(pads.max())
        return s, gap

    def _pair_thickness(self, pts: np.ndarray, nrm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Surface points (n, 3) with outward normals (n, 3) whose inward normal leaves the object
        within the opening less ``PAIR_CLEARANCE`` (the distance field, marched in steps of
        ``PAIR_STEP``): their indices (k,), unit normals (n, 3) and the object's thickness there
        (k,) [m]."""
        width = self._jaw[1]
        n = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
        ts = np.arange(PAIR_STEP, width - PAIR_CLEARANCE, PAIR_STEP)
        if len(ts) == 0:
            return np.zeros(0, dtype=np.int64), n, np.zeros(0)
        probe = pts[:, None, :] - ts[None, :, None] * n[:, None, :]  # (n, T, 3)
        outside = self.sdf_distance(probe.reshape(-1, 3)).reshape(len(pts), len(ts)) > 0
        # the first exit after having been inside (the first probe is just inside the surface)
        exits = outside & ~outside[:, :1]
        idx = np.flatnonzero(exits.any(axis=1))
        return idx, n, ts[np.argmax(exits[idx], axis=1)]

    def pair_grasps(self, n: int, rng: np.random.Generator,
                    kept_T: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Two-finger grippers: grasp states (k, V) across surface pairs, chosen by a predicted
        closing rather than annealed (an antipodal sampler: the annealer's coarse test lets a
        pad cross a thin wall, and its chains gather where the energy is lowest, so on an object
        wider than the opening almost everywhere few of its states close on both pads and most
        of those are near-duplicates).

        For n random surface points with a pair (:meth:`_pair_thickness`), ``PAIR_VARIANTS``
        palm poses each (:meth:`_pair_variants`). A pose is a candidate where the open gripper
        is free (the fine samples against the distance field; the first ``PAIR_CLOSINGS`` free
        ones of a point go on), where closing is predicted to touch with both fingers
        (:meth:`_pair_closing`) and where its palm pose is no
        near-duplicate of one in ``kept_T`` (N, 4, 4) (``dedup_threshold``: the grasp would be
        dropped). Of each point's candidates the one of lowest predicted energy is taken, and
        of those the ``PAIR_KEEP`` share of lowest predicted energy is used (the best of what
        is still new, round by round). Returns the states (open fingers) and the number of
        postures tested."""
        V = len(self.space.names)
        if self._gap is None or n <= 0:
            return np.zeros((0, V)), 0
        pts, nrm = sample_surface(self.vertices, self.faces, n, rng)
        idx, nn, thick = self._pair_thickness(pts, nrm)
        m = len(idx)
        if m == 0:
            return np.zeros((0, V)), 0
        T = self._pair_variants(pts[idx], nn[idx], thick, rng)
        th = np.broadcast_to(thick, (PAIR_VARIANTS, m)).reshape(-1)
        base = T @ invert(self.gripper.T_palm_in_base)
        q_open = np.broadcast_to(self._q_open_d, (len(T), len(self._q_open_d)))
        free = self.sweep_penetration(self.kin.geom_T(self.forward(base, q_open))).max(axis=1)
        free = (free <= self.cfg.collision_margin).reshape(PAIR_VARIANTS, m)
        lv = np.flatnonzero(free & (np.cumsum(free, axis=0) <= PAIR_CLOSINGS))  # the first few
        ok, energy = np.zeros(len(T), dtype=bool), np.full(len(T), np.inf)
        if len(lv):
            ok[lv], energy[lv] = self._pair_closing(base[lv], th[lv])
        ok[ok] = ~near_any(T[ok], kept_T, self.radius, self.cfg.dedup_threshold)
        energy = np.where(ok, energy, np.inf).reshape(PAIR_VARIANTS, m)
        best = np.argmin(energy, axis=0)
        e_best = energy[best, np.arange(m)]
        has = np.flatnonzero(np.isfinite(e_best))
        has = has[np.argsort(e_best[has], kind="stable")[: math.ceil(PAIR_KEEP * len(has))]]
        sel = best[has] * m + has
        x = self.space.encode(T[sel], np.broadcast_to(self._q_open_d, (len(sel), len(self._q_open_d))))
        return x, len(T) + (PAIR_BISECTIONS + 1) * len(lv)

    def _pair_variants(self, pts: np.ndarray, nrm: np.ndarray, thick: np.ndarray,
                       rng: np.random.Generator) -> np.ndarray:
        """``PAIR_VARIANTS`` palm poses (K * m, 4, 4) (variant-major) for each of m surface
        pairs (points (m, 3), unit outward normals (m, 3), thickness (m,)): the pads' midpoint
        on the pair's midpoint, the closing axis along the normal, the approach a random
        direction across it and the pair at a random depth along the pads' virtual contacts."""
        axis, _, mid = self._jaw
        K, m = PAIR_VARIANTS, len(pts)
        centre = pts - 0.5 * thick[:, None] * nrm
        A = -nrm
        Z = _across(A, K, rng)
        za = np.array([0.0, 0.0, 1.0])
        palm = np.stack([axis, np.cross(za, axis), za], axis=0)  # rows: palm-frame A, B, Z
        R = np.stack([np.broadcast_to(A, Z.shape), np.cross(Z, A), Z], axis=3) @ palm
        depth = rng.uniform(*self._pad_span, (K, m)) - mid[2]
        T = np.tile(np.eye(4), (K, m, 1, 1))
        T[..., :3, :3] = R
        T[..., :3, 3] = centre[None] - np.einsum("kmij,kmj->kmi", R, mid + depth[..., None] * za)
        return T.reshape(-1, 4, 4)

    def _pair_closing(self, base: np.ndarray, thick: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The predicted closing of open grippers (base poses (B, 4, 4)) across pairs of
        thickness (B,) [m]: all driven joints closed together to the fraction where the pads are
        as far apart as the pair is thick (the gap table), bisected ``PAIR_BISECTIONS`` times
        from one ``PAIR_OPEN_GAP`` wider (the fine samples against the distance field). Returns
        (B,) bool, free there with a virtual contact of each finger within
        ``contact_threshold``, and (B,) the energy there."""
        s_tab, gap_tab = self._gap
        margin = self.cfg.collision_margin
        hi = np.interp(thick, gap_tab[::-1], s_tab[::-1])  # np.interp wants increasing gaps
        lo = np.interp(thick + PAIR_OPEN_GAP, gap_tab[::-1], s_tab[::-1])

        def closed(f: np.ndarray):
            fk = self.forward(base, self._q_open_d + f[:, None] * (self.q_close - self._q_open_d))
            return self.sweep_penetration(self.kin.geom_T(fk)).max(axis=1), fk

        for _ in range(PAIR_BISECTIONS):
            f = 0.5 * (lo + hi)
            bad = closed(f)[0] > AUTOGRASP_MARGIN * margin
            lo, hi = np.where(bad, lo, f), np.where(bad, f, hi)
        pen, fk = closed(lo)
        e = self.energy(*self.kin.contacts(fk), self.sdf_query)
        touch = np.abs(e.contact_distance) <= self.cfg.contact_threshold
        both = touch[:, self._fingers[0]].any(axis=1) & touch[:, self._fingers[1]].any(axis=1)
        return both & (pen <= margin), e.total

    def _pair_poses(self, pts: np.ndarray, nrm: np.ndarray,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Palm poses with the jaws across surface pairs: for surface points (n, 3) with outward
        normals (n, 3), the object's thickness along -normal (the distance field, marched in
        steps of ``PAIR_STEP`` up to the opening); where it fits between the pads with
        ``PAIR_CLEARANCE`` to spare, a pose that puts the pads' midpoint at the pair's midpoint,
        the closing axis along the normal and the approach axis a random direction across it.
        Returns the indices of the points with a pair and their palm poses (k, 4, 4)."""
        axis, width, mid = self._jaw
        idx, n, thick = self._pair_thickness(pts, nrm)
        if len(idx) == 0:
            return idx, np.zeros((0, 4, 4))
        centre = pts[idx] - 0.5 * thick[:, None] * n[idx]
        # object frame: closing axis A = -n (from the first pad, outside the point, inward),
        # approach Z a random unit vector across it, B = Z x A
        A = -n[idx]
        # of PAIR_APPROACHES random approach directions the one whose palm is farthest outside
        Z = _across(A, PAIR_APPROACHES, rng)
        palm_d = self.sdf_distance((centre - mid[2] * Z).reshape(-1, 3)).reshape(PAIR_APPROACHES, -1)
        Z = Z[np.argmax(palm_d, axis=0), np.arange(len(idx))]
        B = np.cross(Z, A)
        za = np.array([0.0, 0.0, 1.0])
        pb = np.cross(za, axis)
        world = np.stack([A, B, Z], axis=2)  # columns
        # columns axis, pb, za: R turns the palm's closing axis onto -A and pb onto -B (the pads
        # swapped, a half turn about Z from _pair_variants' frame: the same grasp for a jaw
        # symmetric about its approach axis)
        palm = np.stack([axis, pb, za], axis=1)
        R = world @ palm
        T = np.tile(np.eye(4), (len(idx), 1, 1))
        T[:, :3, :3] = R
        T[:, :3, 3] = centre - np.einsum("bij,j->bi", R, mid)
        return idx, T

    # -------------------------------------------------------------------- one round

    def round(self, n_chains: int, rng: np.random.Generator,
              kept_T: np.ndarray | None = None) -> tuple[Candidates, dict]:
        """Anneal ``n_chains`` chains, close, check exactly; the legal, touching grasps.

        A two-finger gripper closes as well the surface-pair grasps (:meth:`pair_grasps`) of
        ``n_chains`` random surface points that are no near-duplicates of the palm poses
        ``kept_T`` (N, 4, 4) kept so far."""
        cfg = self.cfg
        t0 = time.perf_counter()
        x0 = self.initial_states(n_chains, rng)
        res = anneal(x0, self.evaluate, self.space.bounds, self.schedule, rng,
                     tries=cfg.neighbor_tries, windows=cfg.states_per_chain)
        if cfg.states_per_chain > 1:
            xs, es = res.window_x.reshape(-1, x0.shape[1]), res.window_energy.ravel()
        else:
            xs, es = res.best_x, res.best_energy
        ok = np.isfinite(es)
        x = xs[ok]
        n_desc = 0
        if DESCENT_ITERATIONS:
            dres = descend(x, es[ok], self.evaluate, self.energy_of, self.space.bounds,
                           DESCENT_ITERATIONS, DESCENT_STEP, DESCENT_TOL)
            x, n_desc = dres.x, dres.evaluations
        n_legal = len(x)
        xp, n_pair = self.pair_grasps(n_chains, rng, kept_T)  # none for other grippers
        x, n_desc = np.concatenate([x, xp]), n_desc + n_pair
        t1 = time.perf_counter()
        qd0 = self.space.driven(x)
        base = self.back_off(self.space.base_T(x), qd0)
        qd0 = self.open_to_legal(base, qd0)
        qd, hit = autograsp(self.kin, self.exact_penetration, base, qd0, self.q_close,
                            AUTOGRASP_MARGIN * cfg.collision_margin, steps=cfg.autograsp_steps,
                            dependence=self.dependence, sweep=self.sweep_penetration)
        fk = self.forward(base, qd)
        pen = self.exact_penetration(self.kin.geom_T(fk)).max(axis=1, initial=0.0)
        if self._fingers is not None:
            base, qd, hit, pen = self._center(base, qd0, qd, hit, pen)
        t2 = time.perf_counter()
        keep = (pen <= cfg.collision_margin) & hit.any(axis=1)
        log.debug("round: %d states, %d legal after closing, %d touching, %d both",
                  len(pen), int((pen <= cfg.collision_margin).sum()), int(hit.any(axis=1).sum()),
                  int(keep.sum()))
        rejected = {"rejected_penetrating": int((pen > cfg.collision_margin).sum()),
                    "rejected_no_touch": int(((pen <= cfg.collision_margin) & ~hit.any(axis=1)).sum()),
                    "rejected_mujoco": int(keep.sum())}
        if self.mujoco_check is not None and keep.any():
            k = np.flatnonzero(keep)
            mj = self.mujoco_check.penetration(self.kin.full_from_driven(qd[k]), base[k])
            eased = mj > cfg.collision_margin
            if eased.any():
                ke = k[eased]
                qd[ke], mj[eased] = self._ease(base[ke], qd0[ke], qd[ke])
                pen[ke] = self.exact_penetration(self.kin.geom_T(self.forward(base[ke], qd[ke]))).max(axis=1)
            pen[k] = np.maximum(pen[k], mj)
            keep[k] = (mj <= cfg.collision_margin) & (pen[k] <= cfg.collision_margin)
        idx = np.flatnonzero(keep)
        rejected["rejected_mujoco"] -= len(idx)
        rejected["rejected_one_finger"] = len(idx)
        fk = self.forward(base[idx], qd[idx])
        pts, nrm = self.kin.contacts(fk)
        e = self.energy(pts, nrm, self.sdf_query)
        d, g = e.contact_distance, e.surface_normal
        touching = np.abs(d) <= cfg.contact_threshold
        if self._fingers is not None:
            # a two-finger grasp is kept only with both fingers on the object: with one, the
            # label stage's contact threshold (2 links) is never reached
            both = touching[:, self._fingers[0]].any(axis=1) & touching[:, self._fingers[1]].any(axis=1)
            sel = np.flatnonzero(both)
            idx, pts, d, g, touching = idx[sel], pts[sel], d[sel], g[sel], touching[sel]
            e = EnergyResult(total=e.total[sel], terms={k: v[sel] for k, v in e.terms.items()},
                             contact_distance=d, surface_normal=g)
        rejected["rejected_one_finger"] -= len(idx)
        eps = np.full(len(idx), np.nan)  # computed for the de-duplicated ones: see epsilon()
        t3 = time.perf_counter()
        palm = base[idx] @ self.gripper.T_palm_in_base
        cand = Candidates({
            "pose": mat_to_pose(palm),
            "joints": self.kin.full_from_driven(qd[idx]),
            "pregrasp_joints": self.kin.full_from_driven(qd0[idx]),
            "energy": e.total, **{f"energy_{t}": v for t, v in e.terms.items()},
            "epsilon": eps, "contact_distance": d, "penetration": pen[idx]})
        info = {"chains": n_chains, "legal_states": len(x), "pair_states": len(x) - n_legal, "kept": len(idx),
                "evaluations": res.evaluations + n_desc, "anneal_s": t1 - t0, "autograsp_s": t2 - t1,
                "score_s": t3 - t2, **rejected}
        return cand, info

    def epsilon(self, palm_pose: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """Ferrari-Canny L1 epsilon (N,) of grasps (palm poses (N, 7), full joints (N, J)) from
        the contacts of their collision geometry (:meth:`touching_contacts`); -1 without closure."""
        if len(palm_pose) == 0:
            return np.zeros(0)
        base = pose_to_mat(palm_pose) @ invert(self.gripper.T_palm_in_base)
        pts, nrm, touch = self.touching_contacts(base, joints[:, self._driven_idx])
        return batch_epsilon(pts, nrm, touch, self.com, self.radius,
                             mu=self.cfg.quality_friction, edges=self.cfg.friction_edges)

    def touching_contacts(self, base: np.ndarray, qd: np.ndarray,
                          k: int = CONTACTS_PER_GEOM) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the collision geometry of B grasps touches the object (for epsilon).

        For each collision geom, up to ``k`` well-spread surface samples within
        ``contact_threshold`` of the object (:func:`~mgg.planner.quality.spread_contacts`),
        projected onto the surface. Returns points (B, G*k, 3) on the object [m], unit normals
        (B, G*k, 3) into the object and (B, G*k) bool, which of them touch.
        """
        thr = self.cfg.contact_threshold
        gT = self.kin.geom_T(self.forward(base, qd))
        b, ng = len(base), len(self.samples.geoms)
        pts = np.zeros((b, ng, k, 3))
        ok = np.zeros((b, ng, k), dtype=bool)
        for j, gs in enumerate(self.samples.geoms):
            near = np.flatnonzero(self.sdf_distance(gT[:, j, :3, 3]) <= gs.radius + thr)
            if len(near) == 0:
                continue
            T = gT[near, j]
            w = np.einsum("bij,pj->bpi", T[:, :3, :3], gs.points) + T[:, None, :3, 3]
            dist = self.sdf_distance(w.reshape(-1, 3)).reshape(w.shape[:2])
            i, o = spread_contacts(w, dist, thr, k)
            pts[near, j] = np.take_along_axis(w, i[..., None], axis=1)
            ok[near, j] = o
        pts, ok = pts.reshape(b, -1, 3), ok.reshape(b, -1)
        d, n = self.sdf_query(pts.reshape(-1, 3))
        d = np.asarray(d, dtype=float).reshape(b, -1)
        n = np.asarray(n, dtype=float).reshape(b, -1, 3)
        return pts - d[..., None] * n, -n, ok

    def _finger_groups(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Virtual contacts of the two fingers of a two-finger gripper (None for other grippers)."""
        if self.gripper.spec.fingers != 2:
            return None
        m = self.gripper.load_model()
        vcs = self.gripper.spec.virtual_contacts
        groups: dict[int, list[int]] = {}
        for i, vc in enumerate(vcs):
            b = self.kin.body_index(vc.body) + 1  # MuJoCo body id
            if b == 1:
                continue
            while int(m.body_parentid[b]) != 1 and int(m.body_parentid[b]) != 0:
                b = int(m.body_parentid[b])
            groups.setdefault(b, []).append(i)
        if len(groups) != 2:
            return None
        a, b = (np.array(v) for v in groups.values())
        return a, b

    def _center(self, base, qd0, qd, hit, pen):
        """Two-finger grippers: shift the palm along the squeeze direction so that both fingers
        touch, then close again from the planned posture; keep the shift where it is legal."""
        ia, ib = self._fingers
        ok = pen <= self.cfg.collision_margin
        pts, nrm = self.kin.contacts(self.forward(base, qd))
        d = self.sdf_distance(pts.reshape(-1, 3)).reshape(pts.shape[:2])
        ka, kb = ia[np.argmin(d[:, ia], axis=1)], ib[np.argmin(d[:, ib], axis=1)]
        rows = np.arange(len(d))
        da, db = d[rows, ka], d[rows, kb]
        na, nb = nrm[rows, ka], nrm[rows, kb]
        axis = na - nb
        axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
        gap = da - db  # moving the palm by v changes da by -v.axis and db by +v.axis
        todo = np.flatnonzero(ok & hit.any(axis=1) & (np.abs(gap) > 0.5 * self.cfg.contact_threshold))
        if len(todo) == 0:
            return base, qd, hit, pen
        b2 = base[todo].copy()
        b2[:, :3, 3] += axis[todo] * (0.5 * gap[todo])[:, None]
        q2, h2 = autograsp(self.kin, self.exact_penetration, b2, qd0[todo], self.q_close,
                           AUTOGRASP_MARGIN * self.cfg.collision_margin, steps=self.cfg.autograsp_steps,
                           dependence=self.dependence, sweep=self.sweep_penetration)
        p2 = self.exact_penetration(self.kin.geom_T(self.forward(b2, q2))).max(axis=1, initial=0.0)
        good = (p2 <= self.cfg.collision_margin) & h2.any(axis=1)
        sel = todo[good]
        base, qd, hit, pen = base.copy(), qd.copy(), hit.copy(), pen.copy()
        base[sel], qd[sel], hit[sel], pen[sel] = b2[good], q2[good], h2[good], p2[good]
        return base, qd, hit, pen

    # -------------------------------------------------------------------- all rounds

    def plan(self, num: int, rng: np.random.Generator,
             progress: Callable[[int, int], None] | None = None) -> Candidates:
        """``num`` de-duplicated candidates (fewer if ``max_rounds`` runs out first)."""
        cfg = self.cfg
        kept: list[Candidates] = []
        kept_T = np.zeros((0, 4, 4))
        have = 0
        # auto: 4 rounds' worth of chains per round needed at full yield, plus 4; past that,
        # rounds go on (up to 4 times as many) while the last rounds still add at least MIN_YIELD
        # new candidates per chain: a gripper that grasps the object rarely (the H5 on the mug's
        # rim and handle) still reaches its number, one that cannot grasp it stops
        soft_rounds = 4 * math.ceil(num / cfg.chains) + 4
        max_rounds = cfg.max_rounds or EXTRA_ROUNDS * soft_rounds
        stats = {"requested": num, "rounds": 0, "chains": 0, "evaluations": 0, "anneal_s": 0.0,
                 "autograsp_s": 0.0, "score_s": 0.0, "dedup_s": 0.0, "closed_legal": 0,
                 "legal_states": 0, "pair_states": 0, "surplus": 0, **dict.fromkeys(REJECTIONS, 0)}
        # new candidates per chain: first guessed from the states each chain gives (most close
        # legally and are new early on), then the last round's; a round is sized to what is
        # still missing at that rate (with 20% to spare), not to ``chains``
        yield_rate = YIELD_GUESS * max(cfg.states_per_chain, 1)
        last: list[float] = []  # new candidates per chain of each round; their recent mean stops
        recent = yield_rate
        t_start = time.perf_counter()
        while have < num and stats["rounds"] < max_rounds:
            if not cfg.max_rounds and stats["rounds"] >= soft_rounds and recent < MIN_YIELD:
                break
            need = num - have
            n_chains = int(min(cfg.chains, max(32, math.ceil(1.2 * need / max(yield_rate, 0.02)))))
            cand, info = self.round(n_chains, rng, kept_T)
            t0 = time.perf_counter()
            palm_T = pose_to_mat(cand["pose"]) if len(cand) else np.zeros((0, 4, 4))
            order = np.argsort(cand["energy"], kind="stable")
            idx = dedup(palm_T, order, self.radius, cfg.dedup_threshold, kept_T)
            stats["rejected_duplicate"] += len(cand) - len(idx)
            stats["surplus"] += max(len(idx) - need, 0)
            yield_rate = len(idx) / n_chains
            last.append(yield_rate)
            recent = float(np.mean(last[-YIELD_ROUNDS:]))
            idx = idx[: need]
            t1 = time.perf_counter()
            stats["dedup_s"] += t1 - t0
            if len(idx):
                new = cand.take(idx)
                new["epsilon"] = self.epsilon(new["pose"], new["joints"])
                stats["score_s"] += time.perf_counter() - t1
                kept.append(new)
                kept_T = np.concatenate([kept_T, palm_T[idx]])
                have += len(idx)
            stats["rounds"] += 1
            stats["chains"] += n_chains
            stats["evaluations"] += info["evaluations"]
            stats["closed_legal"] += info["kept"]
            for k in ("anneal_s", "autograsp_s", "score_s", "legal_states", "pair_states", *REJECTIONS[:-1]):
                stats[k] += info[k]
            log.debug("round %d: %d chains, %d legal closed, %d new (total %d of %d)",
                      stats["rounds"], n_chains, info["kept"], len(idx), have, num)
            if progress is not None:
                progress(have, num)
        stats["seconds"] = time.perf_counter() - t_start
        stats["shortfall"] = num - have
        if have < num:
            why = ", ".join(f"{stats[k]} {k.removeprefix('rejected_').replace('_', ' ')}"
                            for k in REJECTIONS)
            main = max(REJECTIONS, key=lambda k: stats[k])
            stop = ("max_rounds" if stats["rounds"] >= max_rounds else
                    f"the last {min(YIELD_ROUNDS, len(last))} rounds added {recent:.3f} new candidates "
                    f"per chain, under {MIN_YIELD}")
            log.warning("%s on %s: only %d of %d candidates after %d rounds (%s); of %d "
                        "annealed states closed, rejected: %s; mostly %s", self.gripper.name,
                        self.obj.id, have, num, stats["rounds"], stop, stats["legal_states"], why,
                        REJECTION_REASONS[main])
        if not kept:
            contacts = self.kin.contacts(self.kin.forward(self.q_open[None]))[0].shape[1]
            return Candidates.empty(len(self.kin.joint_names), contacts, stats)
        return Candidates.concatenate(kept, stats)


def plan_grasps(gripper: Gripper, obj: PreparedObject, cfg: PlannerConfig, rng: np.random.Generator,
                num: int | None = None,
                progress: Callable[[int, int], None] | None = None) -> Candidates:
    """Plan ``num`` (default ``cfg.num_candidates``) grasps of ``gripper`` on prepared ``obj``."""
    planner = GraspPlanner(gripper, obj, cfg)
    return planner.plan(cfg.num_candidates if num is None else num, rng, progress)


def _across(A: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, m, 3) random unit vectors perpendicular to each of the unit axes A (m, 3)."""
    r = rng.normal(size=(k, len(A), 3))
    Z = r - np.einsum("kij,ij->ki", r, A)[..., None] * A
    return Z / np.maximum(np.linalg.norm(Z, axis=2, keepdims=True), 1e-12)
