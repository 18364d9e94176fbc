"""The labeller: a phase state machine over a batch of grasps, stepped by a backend.

Every grasp goes through the phases of the released code's fall-off test, then (beyond the
paper) a disturbance test:

1. **closing**: the gripper starts at the grasp's joints (``label``) or its open pose
   (``transfer``), the object held still at its start pose by the scene's weld; the driven
   joints are position-controlled toward their closing targets. A grasp that starts with
   the gripper deeper than ``max_penetration`` inside the object is ``penetrating`` and not
   simulated. The contact threshold is looked for at every step: at the first step with at
   least ``threshold`` contact links touching, the joint values are recorded. A grasp that
   has not reached it after ``contact_timeout`` is ``no_contact`` (nothing touched) or
   ``partial_contact`` (fewer links than the threshold touched). Fingers that stop short of
   the threshold because the held object blocks them (a mirrored pair off-centre) stalled for
   ``settle_time`` let the object float (below), so that the closing can finish. A
   gripper whose spec has a ``[contact] squeeze`` labels grasps given with their joints (the
   planner's, closed on the object) pressing on from them with a bounded force: each
   actuator's target lies no further beyond its start than where its servo pushes with that
   share of its force limit (``scene.squeeze_reach``), so no finger overpowers the others and
   throws the object out of the grasp.
2. **settle**: the object stays held ``settle_time`` after the threshold (the grip builds),
   then the weld lets go and the object floats for ``balance_time`` before gravity acts.
   Floating, it is weightless and answers forces as if ``float_inertia`` times as heavy (the
   scene's float constraint), so the finger force the weld carried centres a light object
   instead of throwing it. Every reaction to something sensed comes ``settle_time`` late,
   which is also what makes it exact: the chunk of steps in which a reaction is sensed never
   reaches the step where it acts (chunks are at most ``settle_time`` long while a grasp
   closes; the weld's release and gravity then come at scheduled steps).
3. **test**: every step, the object has fallen when it is ``fall_distance`` from its pose at
   release, or has touched the gripper at no step for ``contact_loss_time`` (the fall time is
   that of the first step without contact); it slipped at the first step it moved
   ``slip_distance`` or turned ``slip_angle``. A grasp whose object and joints have been at
   rest (``rest_speed``) for ``rest_time``, or steady (within the ``steady_*`` bands for
   ``steady_time``, drifting too slowly to slip by the end), is held, and so is one still
   touching after ``test_time``; its fall time is ``test_time``.
4. **disturbance** (held grasps, ``disturbance.enabled``): from the held state, a force on the
   object's centre of mass grows at ``rate`` along each of the palm frame's +-x, +-y, +-z in
   turn, the state restored before each, until the object slips (moves ``slip_distance``,
   turns ``slip_angle`` or loses contact for ``contact_loss_time``) or the force has reached
   ``cap`` and stayed there for ``hold_time`` without a slip. The largest force held per
   direction is ``disturbance``: the ramp's force when the
   slide that ended in the slip began (``onset`` "momentum": after the last step at which the
   object was still relative to a contact link touching it, its momentum relative to the link
   under ``onset_momentum``; "seen": when the slip was seen); their minimum ``robustness``.

The ``transfer`` controller is the paper's: the gripper starts open (pre-shape joints, those
without a closing target, at the given joints' values) and every driven joint closes; a joint
marked ``hold`` stops (its target becomes its value then) a reaction time after a contact
link it moves first touches the object, so each finger stops where it touches; ``squeeze``
joints (the fingers' roots) drive on to their closing targets, and a joint whose links touch
nothing keeps closing: nothing freezes in mid-air. With ``transfer_release = "closed"`` (the
default) the weld lets go once the hand has finished closing: the transfer threshold met and
every actuator's joint within ``closed_tolerance`` of its target or slower than
``closed_speed`` for ``settle_time`` (at the latest ``2 x settle_time`` before the contact
timeout); the released code's rule (``"threshold"``) lets go ``settle_time`` after the
threshold, while the other fingers may still be on their way.

A NaN, a MuJoCo warning or an exploding velocity makes a grasp ``unstable`` (fall time -1)
in the fall-off phases, and ends a disturbance direction at the force reached. The rules are
functions over the batch (:mod:`mgg.sim.rules`) applied to every step of every chunk, so no
outcome depends on the chunk length (``check_every``), the batch size or the threads.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mgg.sim import rules
from mgg.sim.backend import WELD_EASE, WELD_HOLD, WELD_OFF, make_backend
from mgg.sim.controller import MODES, Mode, closing_ctrl, initial_joints, joint_ids
from mgg.sim.results import LabelResults
from mgg.sim.scene import T_PALM_IN_WORLD

if TYPE_CHECKING:  # pragma: no cover
    from mgg.config import DisturbanceConfig
    from mgg.sim.backend import Trace
    from mgg.sim.scene import Scene

HELD, FELL, PARTIAL, NO_CONTACT, PENETRATING, UNSTABLE = (
    "held", "fell", "partial_contact", "no_contact", "penetrating", "unstable")
STALL_SPEED = 1e-3  # [m/s or rad/s] gripper joints slower than this have stopped closing
INF = np.iinfo(np.int64).max // 4
#: disturbance directions in the palm frame: +x, -x, +y, -y, +z, -z
PALM_DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                           dtype=float)


@dataclass
class _Steps:
    """The step counts of the protocol for one scene."""

    settle: int
    timeout: int
    test: int
    loss: int
    rest: int  # 0: never stop early
    steady: int  # steps of the steady window; 0: no steady rule
    cap: int  # disturbance steps per direction up to the cap
    hold: int  # ... and then at the cap
    balance: int  # steps floating weightless between the weld's release and gravity

    @classmethod
    def of(cls, scene: Scene, dist: DisturbanceConfig | None) -> _Steps:
        c, dt = scene.sim, float(scene.model.opt.timestep)
        cap = int(math.ceil(dist.cap / (dist.rate * dt) - 1e-9)) if dist is not None else 0
        hold = int(round(dist.hold_time / dt)) if dist is not None else 0
        return cls(settle=max(1, int(round(c.settle_time / dt))),
                   timeout=int(math.ceil(c.contact_timeout / dt - 1e-9)),
                   test=int(round(c.test_time / dt)), loss=max(1, int(round(c.contact_loss_time / dt))),
                   rest=int(round(c.rest_time / dt)), steady=int(round(c.steady_time / dt)), cap=cap, hold=hold,
                   balance=int(round(c.balance_time / dt)))


class _Slots:
    """Per-slot state of the machine: one row per backend world."""

    def __init__(self, n: int, nu: int, nfeat: int, window: int):
        self.grasp = np.full(n, -1)
        self.step = np.zeros(n, dtype=np.int64)  # steps simulated since the slot's reset
        self.contact = np.full(n, -1, dtype=np.int64)  # step where the threshold was reached
        self.unweld = np.full(n, INF, dtype=np.int64)  # first step without the weld
        self.release = np.full(n, INF, dtype=np.int64)  # first step under gravity (the test's)
        self.float_at = np.full(n, INF, dtype=np.int64)  # first step floating weightless
        self.end = np.full(n, INF, dtype=np.int64)  # first step past the test
        self.blocked_run = np.zeros(n, dtype=np.int64)
        self.still_run = np.zeros(n, dtype=np.int64)  # transfer: steps the hand has been still
        self.lost_run = np.zeros(n, dtype=np.int64)
        self.rest_run = np.zeros(n, dtype=np.int64)
        self.touch_run = np.zeros(n, dtype=np.int64)  # test steps touching in a row
        # the steady rule's last test steps (right-aligned; the last hlen rows are real)
        self.steady = np.zeros((n, max(window - 1, 0), nfeat))
        self.hlen = np.zeros(n, dtype=np.int64)
        self.slip = np.full(n, -1, dtype=np.int64)
        self.touched = np.zeros(n, dtype=bool)
        self.max_links = np.zeros(n, dtype=np.int64)
        self.pos0 = np.zeros((n, 3))
        self.quat0 = np.zeros((n, 4))
        self.ctrl = np.zeros((n, nu))  # closing targets
        self.freeze = np.full((n, nu), INF, dtype=np.int64)  # transfer: step a hold actuator stops
        self.frozen = np.zeros((n, nu))  # its target from then on (its joint's value at the touch)
        self.direction = np.full(n, -1)  # disturbance direction, -1 outside that phase
        self.dist_start = np.zeros(n, dtype=np.int64)
        self.onset = np.full(n, -1, dtype=np.int64)  # last disturbed step the object was still
        self.slip_measure = np.zeros(n)  # disturbance: the last step's slip measure (1 = slipped)
        self.onset_f = np.full(n, -1.0)  # where after it the object began to move (-1: not yet)
        self.still_measure = np.zeros(n)  # the last disturbed step's (< 1: still)
        self.snapshot: list[Any] = [None] * n
        self.total = np.zeros(n, dtype=np.int64)  # every step simulated, all phases

    def clear(self, s: int) -> None:
        self.grasp[s] = -1
        self.contact[s], self.slip[s], self.direction[s] = -1, -1, -1
        self.release[s] = self.unweld[s] = self.float_at[s] = self.end[s] = INF
        self.blocked_run[s] = self.still_run[s] = self.lost_run[s] = self.rest_run[s] = 0
        self.touch_run[s] = 0
        self.hlen[s] = 0
        self.step[s] = self.total[s] = self.max_links[s] = 0
        self.touched[s] = False
        self.freeze[s] = INF
        self.onset[s] = -1
        self.slip_measure[s] = 0.0
        self.onset_f[s], self.still_measure[s] = -1.0, 0.0
        self.snapshot[s] = None


class Labeller:
    """Labels grasps of one scene: ``Labeller(scene, mode, ...).run(poses, joints)``.

    mode "label" starts from the grasps' joints, "transfer" from the open pose;
    disturbance: the test's config, or None for the paper's protocol alone; backend: a
    ``simulation.backend`` name (default the scene's config); jobs: simulation threads.
    """

    def __init__(self, scene: Scene, mode: Mode = "label",
                 disturbance: DisturbanceConfig | None = None, backend: str | None = None,
                 jobs: int = 1, batch: int | None = None):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}; allowed: {', '.join(MODES)}")
        self.scene, self.mode, self.cfg = scene, mode, scene.sim
        self.dist = disturbance if disturbance is not None and disturbance.enabled else None
        self.n = _Steps.of(scene, self.dist)
        self.dt = float(scene.model.opt.timestep)
        self.threshold = scene.threshold if mode == "label" else scene.transfer_threshold
        self.backend_name = backend or self.cfg.backend
        self.jobs, self.batch = max(1, int(jobs)), int(batch or self.cfg.batch)
        m = scene.model
        self.lift = -float(m.body_mass[scene.object_body]) * np.asarray(m.opt.gravity, dtype=float)
        self.push = PALM_DIRECTIONS @ T_PALM_IN_WORLD[:3, :3].T  # (6, 3) world directions
        self.mass = float(m.body_mass[scene.object_body])
        self.gyration = math.sqrt(float(np.sum(m.body_inertia[scene.object_body])) / (2.0 * self.mass))
        self.moves = _links_moved(scene)  # (nu, L): contact links each actuator moves
        self.hold_act = np.asarray(scene.hold_after_contact, dtype=bool)[scene.act_joint]
        self.wait_closed = mode == "transfer" and self.cfg.transfer_release == "closed"
        jnt = joint_ids(scene)[scene.act_joint]
        span = np.diff(m.jnt_range[jnt], axis=1)[:, 0]
        span = np.where(span > 0, span, 1.0)  # an unlimited joint: per radian / metre
        self.closed_tol = self.cfg.closed_tolerance * span  # (nu,)
        self.closed_speed = self.cfg.closed_speed * span
        # the steady rule's bands: object position [m] (3), rotation vector [rad] (3), joints
        nq, c = len(scene.joint_qpos), self.cfg
        self.steady_band = np.concatenate([np.full(3, c.steady_band),
                                           np.full(3, math.radians(c.steady_angle)),
                                           np.full(nq, c.steady_joint_band)])

    # -- the loop -----------------------------------------------------------------------
    def run(self, palm_poses: np.ndarray, joints: np.ndarray | None = None,
            progress: Any = None) -> LabelResults:
        """Label N grasps: palm_poses (N, 7) [m, (w, x, y, z)] in the object frame; joints
        (N, J) start values in ``scene.joint_names`` order (label mode)."""
        poses = np.asarray(palm_poses, dtype=float).reshape(-1, 7)
        nj = len(self.scene.joint_names)
        if joints is not None:
            joints = np.asarray(joints, dtype=float).reshape(len(poses), nj)
        self.res = LabelResults.empty(len(poses), nj)
        # labelling grasps given with their joints (planner grasps, closed on the object): a
        # gripper with a [contact] squeeze presses on from them with a bounded force
        self.squeeze = self.mode == "label" and joints is not None
        #: per grasp, the events that changed the simulation, for replays: step of floating,
        #: of release, steps of the fall-off phases, steps of each disturbance direction
        self.schedule: dict[int, dict[str, Any]] = {}
        self.progress = progress
        t0 = time.perf_counter()
        if len(poses):
            nslots = max(1, min(self.batch, len(poses)))
            self.be = make_backend(self.backend_name, self.scene, nslots, self.jobs)
            try:
                self._loop(poses, joints, nslots)
            finally:
                self.be.close()
        self.res.wall_time, self.res.jobs = time.perf_counter() - t0, self.jobs
        return self.res

    def _loop(self, poses: np.ndarray, joints: np.ndarray | None, nslots: int) -> None:
        self.sl = _Slots(nslots, self.scene.model.nu, len(self.steady_band), self.n.steady)
        self._q0: dict[int, np.ndarray] = {}
        pending = list(range(len(poses)))[::-1]
        while True:
            self._fill(pending, poses, joints)
            act = np.flatnonzero(self.sl.grasp >= 0)
            if not len(act):
                return
            # closing grasps step in chunks no longer than the reaction time (a reaction sensed
            # in a chunk must not act inside it); the others in check_every
            closing = self._reacting(act)
            every = int(self.cfg.check_every)
            for rows, k in ((act[closing], min(every, self.n.settle)), (act[~closing], every)):
                if len(rows):
                    self._chunk(rows, k)

    def _chunk(self, act: np.ndarray, k: int) -> None:
        steps = self.sl.step[act][:, None] + np.arange(k)
        trace = self.be.step(act, *self._controls(act, steps))
        self.sl.step[act] += k
        self.sl.total[act] += k
        self._advance(act, steps, trace)

    def _fill(self, pending: list[int], poses: np.ndarray, joints: np.ndarray | None) -> None:
        free = np.flatnonzero(self.sl.grasp < 0)
        while len(free) and pending:
            take = [pending.pop() for _ in range(min(len(free), len(pending)))]
            slots, starts = [], []
            # the object's start poses of the whole group at once (a bad pose is refused below)
            p = poses[take]
            with np.errstate(all="ignore"):
                world = self.scene.object_start_pose(np.where(np.isfinite(p), p, 0.0))
            for s, g, w in zip(free, take, world, strict=False):
                q = self._start(g, poses[g], None if joints is None else joints[g], w)
                if q is not None:
                    slots.append(s)
                    starts.append(q)
            if slots:
                self._begin(np.array(slots), np.array(starts), np.array(
                    [g for g in take if self.res.status[g] == ""]))
            free = np.flatnonzero(self.sl.grasp < 0)

    def _start(self, g: int, pose: np.ndarray, q: np.ndarray | None,
               object_pose: np.ndarray) -> np.ndarray | None:
        """The start qpos of grasp g (its object at ``object_pose`` in the world), or None (and
        its result) for a grasp not simulated."""
        sc = self.scene
        try:
            q0 = initial_joints(sc, q, self.mode)
        except ValueError as e:
            return self._unsimulated(g, f"bad joints: {e}")
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(q0))):
            return self._unsimulated(g, "non-finite grasp pose or joint values")
        norm = float(np.linalg.norm(pose[3:]))
        if abs(norm - 1.0) >= 1e-3:
            return self._unsimulated(g, f"pose quaternion of norm {norm:.3g}, not 1")
        qpos = np.array(sc.model.qpos0, dtype=float)
        qpos[sc.joint_qpos] = q0
        qpos[sc.object_qpos:sc.object_qpos + 7] = object_pose
        self._q0[g] = q0
        return qpos

    def _unsimulated(self, g: int, why: str) -> None:
        self.res.status[g] = UNSTABLE
        self.res.reasons[g] = why
        self._tick(1)
        return None

    def _begin(self, slots: np.ndarray, qpos: np.ndarray, grasps: np.ndarray) -> None:
        sc, sl = self.scene, self.sl
        sens = self.be.reset(slots, qpos)
        pen = np.where(sens[:, sc.gripper_sensor] > 0, np.maximum(0.0, -sens[:, sc.mindist_sensor]),
                       0.0)
        for s, g, p in zip(slots, grasps, pen, strict=True):
            self.res.penetration[g] = p
            q0 = self._q0.pop(g)
            if p > self.cfg.max_penetration:
                self.res.status[g] = PENETRATING
                self._tick(1)
                continue
            sl.clear(s)
            sl.grasp[s] = g
            sl.ctrl[s] = closing_ctrl(sc, q0, squeeze=self.squeeze)

    def _tick(self, n: int) -> None:
        if self.progress is not None and n:
            self.progress(n)

    # -- controls of the next chunk -----------------------------------------------------
    def _controls(self, act: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, ...]:
        sl = self.sl
        rel = sl.release[act][:, None]
        free = np.minimum(sl.unweld[act], sl.float_at[act])[:, None]
        floating = (steps >= free) & (steps < rel)
        hold = np.where(steps < free, WELD_HOLD, np.where(floating, WELD_EASE, WELD_OFF))
        ctrl = self._targets(act, steps)
        force = np.zeros(steps.shape + (3,))
        force[floating] = self.lift
        d = sl.direction[act]
        if self.dist is not None and np.any(d >= 0):
            k = (steps - sl.dist_start[act][:, None] + 1) * self.dt * self.dist.rate
            push = np.where((d >= 0)[:, None], 1.0, 0.0)[:, :, None] * self.push[np.maximum(d, 0)][:, None]
            force += push * np.minimum(k, self.dist.cap)[:, :, None]
        return ctrl, hold, force

    # -- rules --------------------------------------------------------------------------
    def _advance(self, act: np.ndarray, steps: np.ndarray, tr: Trace) -> None:
        sc, sl, c = self.scene, self.sl, self.cfg
        bad = rules.exploding(tr.qvel, sc.object_dof, c.max_speed)
        bad[:, -1] |= tr.warning != ""
        ku = rules.first_true(bad)
        disturb = sl.direction[act] >= 0
        if self.mode == "transfer" and np.any(~disturb):
            self._touches(act[~disturb], steps[~disturb], _rows(tr, ~disturb))
        closing = (sl.contact[act] < 0) & ~disturb
        if np.any(closing):
            self._closing(act[closing], steps[closing], _rows(tr, closing), ku[closing])
        rest = ~closing & ~disturb
        if np.any(rest):
            self._test(act[rest], steps[rest], _rows(tr, rest), ku[rest])
        if np.any(disturb):
            self._disturb(act[disturb], steps[disturb], _rows(tr, disturb), ku[disturb])

    def _touches(self, act: np.ndarray, steps: np.ndarray, tr: Trace) -> None:
        """Transfer: a ``hold`` actuator stops, at its joint's value, a reaction time after a
        contact link it moves first touches the object; ``squeeze`` actuators drive on, and an
        actuator whose links touch nothing keeps closing to its target."""
        sc, sl = self.scene, self.sl
        touching = tr.sensordata[:, :, sc.link_sensor] > 0  # (n, K, L)
        hit = np.einsum("nkl,al->nka", touching, self.moves) > 0  # (n, K, nu)
        open_ = (sl.freeze[act] == INF) & self.hold_act  # (n, nu)
        hit &= open_[:, None, :]
        if not hit.any():
            return
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)  # (n, nu)
        rows, acts = np.nonzero(first >= 0)
        for i, a in zip(rows, acts, strict=True):
            k = first[i, a]
            s = act[i]
            sl.freeze[s, a] = steps[i, k] + self.n.settle
            sl.frozen[s, a] = tr.qpos[i, k, sc.joint_qpos[sc.act_joint[a]]]

    def _targets(self, act: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """(n, K, nu) actuator targets at each step: the closing targets, or a frozen hold
        actuator's value once it has stopped (transfer)."""
        sl = self.sl
        frozen = steps[:, :, None] >= sl.freeze[act][:, None, :]
        return np.where(frozen, sl.frozen[act][:, None, :], sl.ctrl[act][:, None, :])

    def _closed(self, act: np.ndarray, steps: np.ndarray, tr: Trace) -> np.ndarray:
        """(n, K) transfer: every actuator's joint is at its target or has stopped."""
        sc = self.scene
        target = self._targets(act, steps)
        q = tr.qpos[:, :, sc.joint_qpos[sc.act_joint]]
        v = tr.qvel[:, :, sc.joint_dof[sc.act_joint]]
        done = (np.abs(q - target) < self.closed_tol) | (np.abs(v) < self.closed_speed)
        return done.all(axis=2)

    def _reacting(self, act: np.ndarray) -> np.ndarray:
        """(n,) grasps whose next chunk must be no longer than the reaction time: closing (the
        contact threshold not yet met: its release is a reaction), or (transfer) a hold actuator
        still closing before the test ends. Once the threshold is met the weld's release and
        gravity come at scheduled steps, which a chunk of any length plays step by step."""
        sl = self.sl
        out = sl.contact[act] < 0
        if self.mode == "transfer":
            waiting = np.any((sl.freeze[act] == INF) & self.hold_act, axis=1)
            out |= waiting & (sl.direction[act] < 0) & (sl.step[act] < sl.end[act])
        return out

    def _closing(self, act: np.ndarray, steps: np.ndarray, tr: Trace, ku: np.ndarray) -> None:
        sc, sl, n = self.scene, self.sl, self.n
        valid = steps < n.timeout
        nl = rules.links_touching(tr.sensordata, sc.link_sensor)
        touch = rules.touching(tr.sensordata, sc.gripper_sensor) | (nl > 0)
        ready = valid & (nl >= self.threshold)
        if self.wait_closed:
            still = self._closed(act, steps, tr)
            sruns = rules.runs(still, sl.still_run[act])
            ready &= (sruns >= n.settle) | (steps >= n.timeout - 2 * n.settle)
        kc = rules.first_true(ready)
        blocked = valid & (nl > 0) & rules.stalled(tr.qvel, sc.gripper_dofs, STALL_SPEED)
        blocked &= (sl.float_at[act] == INF)[:, None] & bool(self.cfg.free_when_blocked)
        runs = rules.runs(blocked, sl.blocked_run[act])
        kb = rules.first_true(runs >= n.settle)
        for i, s in enumerate(act):
            g = sl.grasp[s]
            u = ku[i]
            if u != rules.NEVER and (kc[i] != rules.NEVER or steps[i, u] < n.timeout):
                self._finish(s, UNSTABLE, reason=self._why(tr, i, u))  # closing or settling
                continue
            if kc[i] != rules.NEVER:
                k = kc[i]
                sl.contact[s] = steps[i, k]
                sl.unweld[s] = steps[i, k] + n.settle
                sl.release[s] = sl.unweld[s] + n.balance
                sl.end[s] = sl.release[s] + n.test
                self.res.contact_joints[g] = tr.qpos[i, k, sc.joint_qpos]
                self._at_release(i, s, steps, tr)
                continue
            sl.touched[s] |= bool(np.any(valid[i] & touch[i]))
            sl.max_links[s] = max(sl.max_links[s], int(np.max(np.where(valid[i], nl[i], 0))))
            sl.blocked_run[s] = runs[i, -1]
            if self.wait_closed:
                sl.still_run[s] = sruns[i, -1]
            if kb[i] != rules.NEVER:
                sl.float_at[s] = steps[i, kb[i]] + n.settle
            if steps[i, -1] >= n.timeout - 1:
                self.res.n_contact_links[g] = sl.max_links[s]
                self._finish(s, PARTIAL if sl.touched[s] else NO_CONTACT, steps=n.timeout)

    def _at_release(self, i: int, s: int, steps: np.ndarray, tr: Trace) -> None:
        """Record the object's pose and the links touching at the last held step, if in this chunk."""
        sc, sl = self.scene, self.sl
        k = sl.release[s] - 1 - steps[i, 0]
        if 0 <= k < steps.shape[1]:
            a = sc.object_qpos
            sl.pos0[s] = tr.qpos[i, k, a:a + 3]
            sl.quat0[s] = tr.qpos[i, k, a + 3:a + 7]
            nl = np.count_nonzero(tr.sensordata[i, k, sc.link_sensor] > 0)
            self.res.n_contact_links[sl.grasp[s]] = nl

    def _test(self, act: np.ndarray, steps: np.ndarray, tr: Trace, ku: np.ndarray) -> None:
        sc, sl, c, n = self.scene, self.sl, self.cfg, self.n
        for i, s in enumerate(act):
            self._at_release(i, s, steps, tr)
        a = sc.object_qpos
        pos, quat = tr.qpos[:, :, a:a + 3], tr.qpos[:, :, a + 3:a + 7]
        rel, end = sl.release[act][:, None], sl.end[act][:, None]
        valid = (steps >= rel) & (steps < end)
        held_ok = ~valid.any(axis=1)  # still settling: only an instability can end it
        touch = rules.touching(tr.sensordata, sc.gripper_sensor)
        lost = rules.runs(valid & ~touch, sl.lost_run[act])
        far = valid & rules.moved(pos, sl.pos0[act], c.fall_distance)
        slip = valid & (rules.moved(pos, sl.pos0[act], c.slip_distance)
                        | rules.turned(quat, sl.quat0[act], math.radians(c.slip_angle)))
        still = rules.at_rest(tr.qvel, sc.object_dof, sc.gripper_dofs, c.rest_speed,
                              c.rest_joint_speed)
        rest = rules.runs(valid & touch & still, sl.rest_run[act])
        kf = rules.first_true(far)
        kl = rules.first_true(lost >= n.loss)
        kr = rules.first_true(rest >= n.rest) if n.rest > 0 else np.full(len(act), rules.NEVER)
        ks = rules.first_true(slip)
        trun = rules.runs(valid & touch, sl.touch_run[act])
        if n.steady > 0:
            kq = self._steady(act, steps, tr, valid, trun, ks)
            kr = np.where((kq != rules.NEVER) & ((kr == rules.NEVER) | (kq < kr)), kq, kr)
        ke = rules.first_true(steps == end - 1)
        for i, s in enumerate(act):
            if sl.slip[s] < 0 and ks[i] != rules.NEVER:
                sl.slip[s] = steps[i, ks[i]]
            events = [(ku[i], 0), (kf[i], 1), (kl[i], 2), (kr[i], 3), (ke[i], 4)]
            events = [(k, e) for k, e in events if k != rules.NEVER]
            if not events:
                sl.lost_run[s], sl.rest_run[s] = lost[i, -1], rest[i, -1]
                sl.touch_run[s] = trun[i, -1]
                continue
            k, e = min(events)
            if e == 0:
                if held_ok[i] or steps[i, k] < sl.end[s]:
                    self._finish(s, UNSTABLE, reason=self._why(tr, i, k))
                continue
            if e == 1:
                self._fell(s, steps[i, k])
            elif e == 2 or (e == 4 and lost[i, k] > 0):
                self._fell(s, steps[i, k] - lost[i, k] + 1)
            else:
                self._held(i, s, tr, k)

    def _steady(self, act: np.ndarray, steps: np.ndarray, tr: Trace, valid: np.ndarray,
                trun: np.ndarray, ks: np.ndarray) -> np.ndarray:
        """(n,) first step of the chunk at which each grasp's object is steady (see
        ``SimulationConfig.steady_time``), :data:`rules.NEVER` if none: over the last ``steady``
        test steps, touching at each, its position, rotation and the gripper's joints stayed
        within their bands, and its drift over them (distance and turn from the release pose),
        doubled and kept up to the end of the test, would leave it short of the slip limits
        (of the fall distance once it has slipped)."""
        sc, sl, c, w = self.scene, self.sl, self.cfg, self.n.steady
        a = sc.object_qpos
        n, K = valid.shape
        out = np.full(n, rules.NEVER)
        rot = rules.rotation_vector(tr.qpos[:, :, a + 3:a + 7], sl.quat0[act])
        x = np.concatenate([tr.qpos[:, :, a:a + 3], rot, tr.qpos[:, :, sc.joint_qpos]], axis=2)
        # every grasp's rows in test order: its last w - 1 test steps of earlier chunks (right
        # aligned, ``hlen`` of them), then this chunk's steps. The test steps are one range of
        # rows: a chunk's test steps are one range, and a grasp has earlier ones only if its test
        # began before the chunk, so at the chunk's first step
        xs = np.concatenate([sl.steady[act], x], axis=1)  # (n, w - 1 + K, D)
        nv = np.count_nonzero(valid, axis=1)
        first = np.where(nv > 0, np.argmax(valid, axis=1), K)
        lo = w - 1 + first - sl.hlen[act]  # the first test row of xs
        hi = w - 1 + first + nv  # one past the last
        # the next windows' rows: the last w - 1 test rows
        keep = hi[:, None] - (w - 1) + np.arange(w - 1)
        sl.steady[act] = xs[np.arange(n)[:, None], keep]
        sl.hlen[act] = np.minimum(w - 1, hi - lo)
        # the window that ends at row w - 1 + k of xs (the chunk's step k) starts at row k; it
        # is all test steps if k >= lo and w - 1 + k < hi
        k = np.arange(K)
        full = (k >= lo[:, None]) & (k + w - 1 < hi[:, None]) & (trun >= w)
        sel = np.flatnonzero(full.any(axis=1))
        if not len(sel):
            return out
        xs, full, act_s = xs[sel], full[sel], act[sel]
        ok = full & rules.steady(xs, w, self.steady_band)
        dp = xs[:, :, :3] - sl.pos0[act_s][:, None]
        d = np.sqrt(np.einsum("nki,nki->nk", dp, dp))
        turn = np.sqrt(np.einsum("nki,nki->nk", xs[:, :, 3:6], xs[:, :, 3:6]))
        remaining = (sl.end[act_s][:, None] - 1 - steps[sel]) / max(w - 1, 1)
        ks = ks[sel]
        slipped = (sl.slip[act_s] >= 0)[:, None] | ((ks != rules.NEVER)[:, None] & (k >= ks[:, None]))
        lim_d = np.where(slipped, c.fall_distance, c.slip_distance)
        lim_a = np.where(slipped, math.pi, math.radians(c.slip_angle))
        grow_d = np.maximum(d[:, w - 1:] - d[:, :K], 0.0)
        grow_a = np.maximum(turn[:, w - 1:] - turn[:, :K], 0.0)
        ok &= d[:, w - 1:] + 2.0 * grow_d * remaining < lim_d
        ok &= turn[:, w - 1:] + 2.0 * grow_a * remaining < lim_a
        out[sel] = rules.first_true(ok)
        return out

    def _time(self, s: int, step: int) -> float:
        """[s] test time at the end of ``step`` (0-based, counted from the slot's reset)."""
        return float(step - self.sl.release[s] + 1) * self.dt

    def _fell(self, s: int, at: int) -> None:
        sl = self.sl
        t = self._time(s, at)
        slip = self._time(s, sl.slip[s]) if 0 <= sl.slip[s] <= at else t
        self._finish(s, FELL, fall=t, slip=slip)

    def _held(self, i: int, s: int, tr: Trace, k: int) -> None:
        """Grasp in slot s (row i of the chunk's trace) held at the chunk's step k; with the
        disturbance test on, it starts from the state after that step (restored: the slot ran
        on to the chunk's end), so its forces do not depend on where the chunk ended."""
        sl = self.sl
        slip = self._time(s, sl.slip[s]) if sl.slip[s] >= 0 else -1.0
        if self.dist is None:
            self._finish(s, HELD, fall=float(self.cfg.test_time), slip=slip)
            return
        g = sl.grasp[s]
        self.res.status[g], self.res.fall_time[g], self.res.slip_time[g] = HELD, self.cfg.test_time, slip
        sl.snapshot[s] = self.be.snapshot_at(s, tr, i, k)
        self.be.restore(np.array([s]), sl.snapshot[s])
        sl.step[s] = sl.dist_start[s] = sl.step[s] - (tr.qpos.shape[1] - 1 - k)
        self._note(s, disturb=[])
        a = self.scene.object_qpos
        sl.pos0[s], sl.quat0[s] = tr.qpos[i, k, a:a + 3], tr.qpos[i, k, a + 3:a + 7]
        sl.direction[s] = 0
        sl.lost_run[s] = 0
        sl.onset[s] = -1
        sl.slip_measure[s] = 0.0
        sl.onset_f[s], sl.still_measure[s] = -1.0, 0.0
        sl.release[s] = sl.unweld[s] = -1  # no weld, no lift

    def _disturb(self, act: np.ndarray, steps: np.ndarray, tr: Trace, ku: np.ndarray) -> None:
        sc, sl, c, n = self.scene, self.sl, self.cfg, self.n
        a = sc.object_qpos
        pos, quat = tr.qpos[:, :, a:a + 3], tr.qpos[:, :, a + 3:a + 7]
        k_rel = steps - sl.dist_start[act][:, None]  # 0 at the first disturbed step
        end = n.cap + n.hold  # the ramp, then the cap kept
        valid = k_rel < end
        touch = rules.touching(tr.sensordata, sc.gripper_sensor)
        lost = rules.runs(valid & ~touch, sl.lost_run[act])
        measure = rules.slip_measure(pos, quat, sl.pos0[act], sl.quat0[act], c.slip_distance,
                                     math.radians(c.slip_angle))
        slip = valid & ((measure >= 1.0) | (lost >= n.loss))
        ks = rules.first_true(slip | (valid & (np.arange(steps.shape[1]) >= ku[:, None])
                                      & (ku[:, None] != rules.NEVER)))
        # (n, K) < 1 where the object is still relative to a contact link touching it
        sm = self._still_measure(tr) if self.dist.onset == "momentum" else None
        for i, s in enumerate(act):
            g, d = sl.grasp[s], sl.direction[s]
            if ks[i] != rules.NEVER:
                j = ks[i]
                k = float(k_rel[i, j] - (lost[i, j] - 1 if lost[i, j] >= n.loss else 0))
                if lost[i, j] < n.loss and measure[i, j] >= 1.0:
                    # the ramp is continuous: the slip limit was crossed between the last step
                    # and this one, where the measure, linear between them, reaches 1
                    before = measure[i, j - 1] if j > 0 else sl.slip_measure[s]
                    k += rules.crossing(before, measure[i, j])
                if sm is not None:
                    t = self._onset_at(i, s, k_rel, sm[i, :j + 1])
                    if t is not None:
                        k = min(k, t)  # the force when the slide began
                held = min(self.dist.cap, max(0.0, k) * self.dt * self.dist.rate)
            elif k_rel[i, -1] >= end - 1:
                held = float(self.dist.cap)
            else:
                sl.lost_run[s] = lost[i, -1]
                sl.slip_measure[s] = measure[i, -1]
                if sm is not None:
                    self._carry_onset(i, s, k_rel, sm[i])
                continue
            self.res.disturbance[g, d] = held
            self.schedule[g]["disturb"].append(int(sl.step[s] - sl.dist_start[s]))
            if d == len(PALM_DIRECTIONS) - 1:
                self.res.robustness[g] = float(np.min(self.res.disturbance[g]))
                self._finish(s, HELD, fall=self.res.fall_time[g], slip=self.res.slip_time[g])
                continue
            self.be.restore(np.array([s]), sl.snapshot[s])
            sl.step[s] = sl.dist_start[s]
            sl.direction[s] = d + 1
            sl.lost_run[s] = 0
            sl.onset[s] = -1
            sl.slip_measure[s] = 0.0
            sl.onset_f[s], sl.still_measure[s] = -1.0, 0.0

    def _still_measure(self, tr: Trace) -> np.ndarray:
        """(n, K) the object's momentum over ``onset_momentum`` (m |v|, and m r |w| with r its
        radius of gyration, the larger), relative to the world (where the palm is fixed) or to
        a contact link touching it, whichever is smaller; < 1: still (at rest, or moving with a
        finger that yields)."""
        sc, b = self.scene, self.scene.object_dof

        def measure(v: np.ndarray, w: np.ndarray) -> np.ndarray:
            speed = np.sqrt(np.einsum("...i,...i->...", v, v))
            turn = np.sqrt(np.einsum("...i,...i->...", w, w))
            return self.mass * np.maximum(speed, self.gyration * turn) / self.dist.onset_momentum

        world = measure(tr.qvel[:, :, b:b + 3], tr.qvel[:, :, b + 3:b + 6])
        touch = tr.sensordata[:, :, sc.link_sensor] > 0  # (n, K, L)
        rel = tr.sensordata[:, :, sc.link_relvel]  # (n, K, L, 6)
        links = np.where(touch, measure(rel[..., :3], rel[..., 3:]), np.inf)
        return np.minimum(world, links.min(axis=2))

    def _onset_at(self, i: int, s: int, k_rel: np.ndarray, sm: np.ndarray) -> float | None:
        """The ramp time (in steps, like the slip's) at which the object last began to move
        before the chunk's rows ``sm`` of slot s (row i): after its last still step, where the
        measure, linear between steps, reaches 1; None if it never was still."""
        sl = self.sl
        j, f = _last_still(sm)
        if j >= 0:
            if f < 0:
                return None  # still at the slip itself: no earlier onset
            return float(k_rel[i, j] + 1) + f
        if sl.onset[s] < 0:
            return None
        f = sl.onset_f[s] if sl.onset_f[s] >= 0 else rules.crossing(sl.still_measure[s], sm[0])
        return float(sl.onset[s] + 1) + f

    def _carry_onset(self, i: int, s: int, k_rel: np.ndarray, sm: np.ndarray) -> None:
        """Keep slot s's last still step (and where the motion after it began) for the next chunk."""
        sl = self.sl
        j, f = _last_still(sm)
        if j >= 0:
            sl.onset[s], sl.onset_f[s] = k_rel[i, j], f
        elif sl.onset[s] >= 0 and sl.onset_f[s] < 0:
            sl.onset_f[s] = rules.crossing(sl.still_measure[s], sm[0])
        sl.still_measure[s] = sm[-1]

    def _note(self, s: int, **extra: Any) -> None:
        sl = self.sl
        free = min(sl.float_at[s], sl.unweld[s])  # the object floats from here to the release
        self.schedule[int(sl.grasp[s])] = {
            "float": int(free) if 0 <= free < sl.release[s] else -1,
            "release": int(sl.release[s]) if 0 <= sl.release[s] < INF else -1,
            "falloff_steps": int(sl.step[s]), **extra}

    def _why(self, tr: Trace, i: int, k: int) -> str:
        if tr.warning[i] and k == tr.qvel.shape[1] - 1:
            return f"MuJoCo warning {tr.warning[i]}"
        v = tr.qvel[i, k]
        if not np.all(np.isfinite(v)):
            return "NaN in the state"
        return f"a velocity above max_speed {self.cfg.max_speed:g} m/s (object) or 10 x that"

    def _finish(self, s: int, status: str, fall: float = -1.0, slip: float = -1.0,
                reason: str = "", steps: int | None = None) -> None:
        sl, r = self.sl, self.res
        g = sl.grasp[s]
        r.status[g] = status
        ok = status in (HELD, FELL)
        r.fall_time[g] = fall if ok else -1.0
        r.slip_time[g] = slip if ok else -1.0
        if status != HELD:
            r.disturbance[g] = 0.0
            r.robustness[g] = 0.0
        if reason:
            r.reasons[g] = reason
        r.steps[g] = sl.total[s] if steps is None else steps
        if g not in self.schedule:
            self._note(s)
        sl.clear(s)
        self._tick(1)


def _links_moved(scene: Scene) -> np.ndarray:
    """(nu, L) bool: contact link l is in the subtree moved by actuator a's joint."""
    import mujoco

    m = scene.model
    link_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in scene.link_names]
    out = np.zeros((m.nu, len(link_body)), dtype=bool)
    for a in range(m.nu):
        root = int(m.jnt_bodyid[int(m.actuator_trnid[a, 0])])
        for li, b in enumerate(link_body):
            while b > 0 and b != root:
                b = int(m.body_parentid[b])
            out[a, li] = b == root
    return out


def _last_still(sm: np.ndarray) -> tuple[int, float]:
    """The last row of ``sm`` (K,) at which the object is still (< 1), -1 if none, and where
    between it and the next row the measure, linear between them, reaches 1 (-1.0 if it is the
    last row)."""
    still = np.flatnonzero(sm < 1.0)
    if not len(still):
        return -1, -1.0
    j = int(still[-1])
    return j, (rules.crossing(sm[j], sm[j + 1]) if j < len(sm) - 1 else -1.0)


def _rows(tr: Trace, mask: np.ndarray) -> Trace:
    if mask.all():  # the usual case: one phase per chunk (no copy)
        return tr
    from mgg.sim.backend import Trace

    return Trace(tr.qpos[mask], tr.qvel[mask], tr.sensordata[mask], tr.warning[mask],
                 None if tr.state is None else tr.state[mask])


def default_jobs() -> int:
    """Worker threads to use when 0 is asked for: every core this process may use."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def label_batch(scene: Scene, palm_poses: np.ndarray, joints: np.ndarray | None = None,
                mode: Mode = "label", jobs: int = 1, progress: Any = None,
                disturbance: DisturbanceConfig | None = None,
                backend: str | None = None) -> LabelResults:
    """Label N grasps of one scene (see the module's docstring): a :class:`LabelResults`.

    palm_poses (N, 7) palm poses in the object frame [m, (w, x, y, z)]; joints (N, J)
    start joint values (label mode; ignored in transfer mode, which starts open); jobs:
    simulation threads (0 = every core); progress: called with the number of grasps just
    finished. Results do not depend on ``jobs``, ``simulation.batch`` or ``check_every``.
    """
    jobs = default_jobs() if jobs <= 0 else int(jobs)
    return Labeller(scene, mode, disturbance, backend, jobs).run(palm_poses, joints, progress)
