"""The MuJoCo CPU backend: chunks stepped by ``mujoco.rollout``, one MjData per thread.

``rollout`` applies each step's controls (actuator targets, the object weld's switch, the
force on the object) and records every step's state and sensors in C, so the labeller reads
every step without Python per step. Each slot's whole simulation state (``mjSTATE_INTEGRATION``:
the physics, the solver's warm start and the inputs) is kept in one array row between chunks
and each chunk starts from it, so chunks of any length give bit-identical physics to one long
run, and a batch of 64 grasps needs no 64 MjData (0.3-0.5 ms each to make in MuJoCo's Python
bindings). Slots are split over ``jobs`` threads, each with its own MjData; ``rollout``
releases the GIL.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from mgg.sim.backend import WELD_EASE, WELD_HOLD, Backend, Trace

if TYPE_CHECKING:  # pragma: no cover
    from mgg.sim.scene import Scene

_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_INERTIA",
             "mjWARN_CONTACTFULL", "mjWARN_CNSTRFULL")


class MujocoBackend(Backend):
    """MuJoCo's C library on CPU threads."""

    name = "mujoco"

    def __init__(self, scene: Scene, slots: int, jobs: int = 1):
        import mujoco
        from mujoco import _rollout

        super().__init__(scene, slots, jobs)
        m = self.model = scene.model
        self._mj = mujoco
        self._work = [mujoco.MjData(m) for _ in range(self.jobs)]  # one per thread
        self._rollouts = [_rollout.Rollout(nthread=0) for _ in range(self.jobs)]
        self._pool = ThreadPoolExecutor(self.jobs) if self.jobs > 1 else None
        st = mujoco.mjtState
        self._full = int(st.mjSTATE_FULLPHYSICS)
        self._whole = int(st.mjSTATE_INTEGRATION)
        # rollout starts each chunk from a reset MjData: every input that is not physics state
        # (targets, the weld switch, the force, the weld's anchor) is given per step
        self._cspec = int(st.mjSTATE_CTRL | st.mjSTATE_XFRC_APPLIED | st.mjSTATE_EQ_ACTIVE
                          | st.mjSTATE_MOCAP_POS | st.mjSTATE_MOCAP_QUAT)
        self.nstate = mujoco.mj_stateSize(m, self._full)
        self._states = np.zeros((self.slots, mujoco.mj_stateSize(m, self._whole)))  # per slot
        self._pending = [""] * self.slots  # a warning raised at a slot's reset, not yet reported
        self._qpos0 = mujoco.mj_stateSize(m, int(st.mjSTATE_TIME))  # state = time, qpos, qvel, ...
        self._eq0 = np.asarray(m.eq_active0, dtype=float)
        # control vector layout (mjtState bit order): ctrl (nu), xfrc_applied (6 nbody),
        # eq_active (neq), mocap_pos (3 nmocap), mocap_quat (4 nmocap)
        self._xfrc = m.nu + 6 * scene.object_body  # columns of the force on the object
        self._eq = m.nu + 6 * m.nbody
        self._mpos = self._eq + m.neq
        self._mquat = self._mpos + 3 * m.nmocap
        self._nc = self._mquat + 4 * m.nmocap
        self._mocap = np.zeros((self.slots, 7 * m.nmocap))  # every slot's mocap poses
        self._warn = [int(getattr(mujoco.mjtWarning, w)) for w in _WARNINGS]
        self._scratch = None  # an MjData for snapshot_at

    # -- one slot -----------------------------------------------------------------------
    def _roll(self, worker: int, slot: int, control: np.ndarray, state: np.ndarray,
              sens: np.ndarray) -> str:
        mj, m, d = self._mj, self.model, self._work[worker]
        mj.mj_setState(m, d, self._states[slot], self._whole)
        s0 = np.empty((1, self.nstate))
        mj.mj_getState(m, d, s0[0], self._full)
        warm = d.qacc_warmstart.copy()[None]
        self._rollouts[worker].rollout([m], [d], control.shape[1], self._cspec, s0, warm,
                                       control, state, sens, None)
        mj.mj_getState(m, d, self._states[slot], self._whole)
        found, self._pending[slot] = self._pending[slot] or self._warning(d), ""
        return found

    def _warning(self, d: Any) -> str:
        """The first of MuJoCo's warnings ``d`` raised since the last look ("" if none); its
        counters are cleared (the MjData goes on to other slots)."""
        found = ""
        for w, name in zip(self._warn, _WARNINGS, strict=True):
            if d.warning[w].number > 0:
                found = found or name
                d.warning[w].number = 0
        return found

    def load_into(self, slot: int, data: Any) -> None:
        """Put slot ``slot``'s whole simulation state into the MjData ``data`` (of this model)."""
        self._mj.mj_setState(self.model, data, self._states[int(slot)], self._whole)

    def _map(self, fn, rows: np.ndarray) -> list:
        if self._pool is None or len(rows) < 2:
            return [fn(0, i) for i in range(len(rows))]
        parts = np.array_split(np.arange(len(rows)), min(self.jobs, len(rows)))
        futs = [self._pool.submit(lambda w, idx: [fn(w, i) for i in idx], w, idx)
                for w, idx in enumerate(parts)]
        out: list = []
        for f in futs:
            out.extend(f.result())
        return out

    # -- the interface ------------------------------------------------------------------
    def reset(self, slots: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        mj, m, sc = self._mj, self.model, self.scene
        a = sc.object_qpos
        out = np.empty((len(slots), m.nsensordata))
        d = self._work[0]
        for i, s in enumerate(slots):
            mj.mj_resetData(m, d)
            d.qpos[:] = qpos[i]
            d.mocap_pos[sc.anchor_mocap] = qpos[i, a:a + 3]
            d.mocap_quat[sc.anchor_mocap] = qpos[i, a + 3:a + 7]
            d.eq_active[sc.hold_eq] = 1
            mj.mj_forward(m, d)  # mj_resetData cleared what an earlier slot left
            self._pending[int(s)] = self._warning(d)  # reported with the slot's first chunk
            out[i] = d.sensordata
            self._mocap[int(s)] = np.concatenate([d.mocap_pos.ravel(), d.mocap_quat.ravel()])
            mj.mj_getState(m, d, self._states[int(s)], self._whole)
        return out

    def step(self, slots: np.ndarray, ctrl: np.ndarray, hold: np.ndarray,
             force: np.ndarray) -> Trace:
        m = self.model
        n, k = hold.shape
        control = np.zeros((n, k, self._nc))
        control[:, :, :m.nu] = ctrl
        control[:, :, self._eq:self._mpos] = self._eq0
        control[:, :, self._eq + self.scene.hold_eq] = hold == WELD_HOLD
        if self.scene.float_eq >= 0:
            control[:, :, self._eq + self.scene.float_eq] = hold == WELD_EASE
        control[:, :, self._mpos:] = self._mocap[np.asarray(slots)][:, None, :]
        control[:, :, self._xfrc:self._xfrc + 3] = force
        state = np.empty((n, k, self.nstate))
        sens = np.empty((n, k, m.nsensordata))

        def one(worker: int, i: int) -> str:
            return self._roll(worker, int(slots[i]), control[i:i + 1], state[i:i + 1],
                              sens[i:i + 1])

        warnings = self._map(one, np.asarray(slots))
        q0 = self._qpos0
        return Trace(qpos=state[:, :, q0:q0 + m.nq], qvel=state[:, :, q0 + m.nq:q0 + m.nq + m.nv],
                     sensordata=sens, warning=np.array(warnings, dtype=object), state=state)

    def snapshot(self, slots: np.ndarray) -> Any:
        return self._states[np.asarray(slots, dtype=int)].copy()

    def snapshot_at(self, slot: int, trace: Trace, row: int, k: int) -> Any:
        mj, m = self._mj, self.model
        if self._scratch is None:
            self._scratch = mj.MjData(m)
        d = self._scratch
        mj.mj_setState(m, d, self._states[int(slot)], self._whole)  # the slot's inputs (targets, weld, anchor)
        mj.mj_setState(m, d, trace.state[row, k], self._full)
        d.qacc_warmstart[:] = 0.0  # the solver's start is not the state's: the same for any chunk
        out = np.empty((1, mj.mj_stateSize(m, self._whole)))
        mj.mj_getState(m, d, out[0], self._whole)
        return out

    def restore(self, slots: np.ndarray, snapshot: Any) -> None:
        self._states[np.asarray(slots, dtype=int)] = snapshot

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
