"""The MuJoCo Warp backend: every slot is one world of one ``mujoco_warp`` batch.

The scene's compiled ``MjModel`` goes to the device once (``mjw.put_model``) and the slots
become the worlds of one ``mjw.make_data(nworld=slots)``. A chunk of K steps uploads the
chunk's controls once (targets, the object weld's switch, the force on the object) and, per
step, copies that step's row into the worlds' ``ctrl`` / ``eq_active`` / ``xfrc_applied``,
calls ``mjw.step`` and copies ``qpos`` / ``qvel`` / ``sensordata`` into per-chunk device
buffers, read back once per chunk. The anchor's mocap pose is set at reset (it never moves
during a grasp).

A batch steps every world at every step, but the interface steps only ``slots`` (the labeller
steps grasps still closing and the others in separate chunks of different lengths): the
integration state (``mjSTATE_INTEGRATION``'s fields) of every other world in use is copied
before the chunk and put back after it, so those worlds do not advance (their steps are spent
for nothing: see ``device`` world-steps in ``scripts/bench_warp.py``). Worlds not yet used, and
a world whose state became NaN, are parked: the object held 100 m above the gripper, so they
have no contacts (no solver work, nothing to diverge) until :meth:`reset`. ``jobs`` is unused:
Warp runs a CPU kernel on one thread.

The device: ``MGG_WARP_DEVICE`` (a Warp device name: ``cpu``, ``cuda:0``), else the first
CUDA device, else the CPU (``wp.ScopedDevice("cpu")``; correct, but slow: a correctness
target, not a speed path).

What this backend does differently from the CPU one (MuJoCo 4.0.1's C library), measured on
the Warp CPU device against it (``tests/test_warp.py``; 220 planner candidates each of Franka /
mug and Shadow hand / 5 cm cube: statuses agree on 219/220 and 215/220, held fall times equal,
fall times of grasps that fell in both equal on 55/56 and 53/67, within 10 ms on 55/56 and
62/67):

- **float32.** MuJoCo Warp computes in single precision (the C library in double). The model
  is the same, and at a grasp's start the contact sensors agree (links touching: 220/220;
  gripper contact count: 219/220, one multiccd point fewer once; distance within 4e-7 m), but
  the difference grows through contact and the solver. Every differing label measured is a
  grasp whose object tumbles after release (moved 3 to 10 cm, turned 20 to 60 degrees, far
  past the slip rule) and is caught again on one backend only: 4 fall on one side (contact
  lost for the contact-loss rule's 10 steps or more) where the other lost it for at most 9
  steps, 2 lose contact on the CPU in the last 16 ms of the 3 s test. Such trajectories are
  chaotic; float32 decides which side of a rule they land.
- **Every feature the scenes use is implemented**: contact sensors (``found`` and ``dist``,
  body and subtree matching: the sensors the labeller reads), multi-point CCD (multiccd),
  the noslip solver, elliptic cones, implicitfast, Newton, weld and joint equalities, mesh
  (convex hull) collision against box / capsule / cylinder / sphere / mesh. ``put_model``
  accepts every scene, so nothing is replaced by a workaround.
- **Contact and constraint buffers are fixed in size** (``nconmax`` / ``njmax`` per world,
  from the model's geom count here, not MuJoCo Warp's small default; the contact buffer is
  shared by all worlds, so an overflow marks every world of that chunk). The backend reads
  ``Data.overflow`` after each chunk and reports it as the worlds' warning
  (``mjWARN_CONTACTFULL`` for the collision buffers, ``mjWARN_CNSTRFULL`` for constraint
  rows), as MuJoCo would; none happened in the measurements above.
- **No MuJoCo warnings.** MuJoCo Warp has no ``mjWARN_BADQACC`` check (nor its reset of the
  data): a diverging world carries NaN. The backend reports a world whose qpos or qvel became
  non-finite during a chunk as the warning ``"NaN in the state"`` (the labeller marks it
  unstable, as it does a MuJoCo warning) and parks the world; the NaN is also in the trace.
  The solver's iteration limit (``OverflowType.ITERATIONS``) is not a warning, as in MuJoCo.
- **The batch is not quite invisible.** A world's steps are bit-identical whatever the number
  of worlds, whatever the other worlds do, across resets and the put-back of worlds outside a
  chunk (checked); yet labelling the same grasps with ``simulation.batch`` 24 and 7 gave the
  same statuses and fall times but contact joints differing by up to 4e-8 (float32's last
  bits) on 4 of 24 grasps, and one rest-stop 100 steps later. The CPU backend's results do
  not depend on the batch at all. Cause not found (contact ordering across worlds is the
  suspect; ``opt.deterministic`` did not change it on the CPU device).
"""

from __future__ import annotations

# imported here, not lazily: without the warp extra, importing this module is what fails, and
# make_backend turns that into one error line naming the extra
import os
from typing import TYPE_CHECKING, Any

import mujoco_warp as mjw
import numpy as np
import warp as wp

from mgg.sim.backend import WELD_EASE, WELD_HOLD, Backend, Trace

if TYPE_CHECKING:  # pragma: no cover
    from mgg.sim.scene import Scene

#: environment variable naming the Warp device ("cpu", "cuda", "cuda:1")
DEVICE_ENV = "MGG_WARP_DEVICE"
NAN_WARNING = "NaN in the state"
_PARK_HEIGHT = 100.0  # [m] above the gripper: where an idle world keeps its object

# MuJoCo Warp's OverflowType bits -> the MuJoCo warning they stand for
_OVERFLOW = (((1 << 2) | (1 << 3) | (1 << 4) | (1 << 8), "mjWARN_CONTACTFULL"),  # broad/narrow/CCD/EPA
             ((1 << 0) | (1 << 1), "mjWARN_CNSTRFULL"))  # nefc > njmax, Jacobian non-zeros

# the per-world fields of MjData's integration state (mjSTATE_INTEGRATION) that a snapshot keeps
_STATE = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied", "xfrc_applied",
          "eq_active", "mocap_pos", "mocap_quat", "history", "plastic", "userdata")


def choose_device() -> str:
    """The Warp device name to run on: ``$MGG_WARP_DEVICE``, else CUDA if present, else CPU."""
    name = os.environ.get(DEVICE_ENV, "").strip()
    if name:
        return name
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


class WarpBackend(Backend):
    """MuJoCo Warp: all slots stepped at once as the worlds of one batch."""

    name = "warp"

    def __init__(self, scene: Scene, slots: int, jobs: int = 1, device: str | None = None):
        wp.config.quiet = True  # no banner at Warp's (lazy) initialisation
        super().__init__(scene, slots, jobs)
        m = self.model = scene.model
        self.device = wp.get_device(device or choose_device())
        # contact buffers sized from the scene: every gripper geom may touch the object with up
        # to 4 multiccd points (MuJoCo Warp's default, ~48, is for a floor and a few bodies)
        ncollide = int(np.count_nonzero(scene.geom_gripper))
        self.nconmax = int(max(64, 4 * ncollide + 16))
        rows = {3: 3, 4: 4, 6: 6}.get(int(scene.sim.condim), 6)  # elliptic rows per contact
        self.njmax = int(self.nconmax * rows + 6 * m.neq + 2 * m.nv + 16)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(m)
            # overflows are read from Data.overflow and reported per world: no device printf
            self.m.opt.warn_overflow = 0
            # stable contact order, constraint rows and reductions: on a GPU, results that do not
            # change from run to run (Warp's CPU kernels are serial; see the module docstring for
            # what still depends on the batch)
            self.m.opt.deterministic = True
            self.d = mjw.make_data(m, nworld=self.slots, nconmax=self.nconmax, njmax=self.njmax)
        self._eq0 = np.asarray(m.eq_active0, dtype=bool)
        # per-world targets of the last step (idle worlds keep theirs)
        self._ctrl = np.zeros((self.slots, m.nu), dtype=np.float32)
        self._buf_k = -1
        self._active = np.ones(self.slots, dtype=bool)
        self._park(np.arange(self.slots))

    # -- device arrays ------------------------------------------------------------------
    def _buffers(self, k: int) -> None:
        """Per-chunk device buffers for K steps (kept while K does not change)."""
        if k == self._buf_k:
            return
        m, n = self.model, self.slots
        with wp.ScopedDevice(self.device):
            self._in_ctrl = wp.zeros((k, n, m.nu), dtype=float)
            self._in_eq = wp.zeros((k, n, m.neq), dtype=bool)
            self._in_xfrc = wp.zeros((k, n, m.nbody), dtype=wp.spatial_vector)
            self._out_qpos = wp.zeros((k, n, m.nq), dtype=float)
            self._out_qvel = wp.zeros((k, n, m.nv), dtype=float)
            self._out_sens = wp.zeros((k, n, max(1, m.nsensordata)), dtype=float)
        self._buf_k = k

    def _host(self, name: str) -> np.ndarray:
        return getattr(self.d, name).numpy()

    def _set_rows(self, name: str, rows: np.ndarray, values: np.ndarray) -> None:
        """Write ``values`` into rows (worlds) ``rows`` of the data field ``name``."""
        arr = getattr(self.d, name)
        if arr.size == 0:
            return
        host = arr.numpy()  # a view on the CPU device, a copy on CUDA
        host[rows] = values
        if self.device.is_cuda:
            arr.assign(host)

    def _park(self, worlds: np.ndarray) -> None:
        """Put idle worlds where they cost nothing: the object held far from the gripper, at rest.

        A world steps whether or not the labeller uses it; parked, it has no contacts (no solver
        work, nothing to diverge) until :meth:`reset` starts a grasp in it.
        """
        worlds = worlds[self._active[worlds]]
        if not len(worlds):
            return
        sc, m = self.scene, self.model
        q = np.array(m.qpos0, dtype=float)
        q[sc.object_qpos:sc.object_qpos + 7] = (0.0, 0.0, _PARK_HEIGHT, 1.0, 0.0, 0.0, 0.0)
        with wp.ScopedDevice(self.device):
            self._start(worlds, np.broadcast_to(q, (len(worlds), m.nq)))
        self._active[worlds] = False

    def _start(self, worlds: np.ndarray, qpos: np.ndarray) -> None:
        """Reset worlds to rest at ``qpos``, the weld holding the object where it is."""
        m, sc = self.model, self.scene
        a = sc.object_qpos
        mask = np.zeros(self.slots, dtype=bool)
        mask[worlds] = True
        mjw.reset_data(self.m, self.d, reset=wp.array(mask, dtype=bool))
        self._set_rows("qpos", worlds, qpos)
        mocap_pos = self._host("mocap_pos")[worlds].copy()
        mocap_quat = self._host("mocap_quat")[worlds].copy()
        mocap_pos[:, sc.anchor_mocap] = qpos[:, a:a + 3]
        # MuJoCo Warp keeps MuJoCo's (w, x, y, z) in memory (wp.quat is only the container)
        mocap_quat[:, sc.anchor_mocap] = qpos[:, a + 3:a + 7]
        self._set_rows("mocap_pos", worlds, mocap_pos)
        self._set_rows("mocap_quat", worlds, mocap_quat)
        eq = np.broadcast_to(self._eq0, (len(worlds), m.neq)).copy()
        eq[:, sc.hold_eq] = True
        self._set_rows("eq_active", worlds, eq)
        self._ctrl[worlds] = 0.0
        self._set_rows("ctrl", worlds, self._ctrl[worlds])
        self._set_rows("overflow", worlds, 0)

    # -- the interface ------------------------------------------------------------------
    def reset(self, slots: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        slots = np.asarray(slots, dtype=np.int64)
        with wp.ScopedDevice(self.device):
            self._start(slots, np.asarray(qpos, dtype=float))
            self._active[slots] = True
            mjw.forward(self.m, self.d)  # derived quantities only: other worlds' state is untouched
            return self._host("sensordata")[slots].astype(float)

    def step(self, slots: np.ndarray, ctrl: np.ndarray, hold: np.ndarray,
             force: np.ndarray) -> Trace:
        m, sc = self.model, self.scene
        slots = np.asarray(slots, dtype=np.int64)
        n, k = hold.shape
        # a batch steps every world: the others are put back as they were after the chunk
        others = np.ones(self.slots, dtype=bool)
        others[slots] = False
        others = np.flatnonzero(others & self._active)
        with wp.ScopedDevice(self.device):
            kept = self._get(others, _STATE + ("overflow",)) if len(others) else None
        self._buffers(k)
        c = np.broadcast_to(self._ctrl[:, None, :], (self.slots, k, m.nu)).copy()
        c[slots] = ctrl
        self._ctrl[slots] = ctrl[:, -1]
        eq = np.broadcast_to(self._eq0, (self.slots, k, m.neq)).copy()
        eq[:, :, sc.hold_eq] = True
        eq[slots, :, sc.hold_eq] = hold == WELD_HOLD
        if sc.float_eq >= 0:  # inactive elsewhere (eq_active0)
            eq[slots, :, sc.float_eq] = hold == WELD_EASE
        xfrc = np.zeros((self.slots, k, m.nbody, 6), dtype=np.float32)
        # (force, torque) as in MuJoCo: MuJoCo Warp's get_data_into copies it unchanged
        xfrc[slots, :, sc.object_body, :3] = force
        with wp.ScopedDevice(self.device):
            self._in_ctrl.assign(np.ascontiguousarray(c.transpose(1, 0, 2), dtype=np.float32))
            self._in_eq.assign(np.ascontiguousarray(eq.transpose(1, 0, 2)))
            self._in_xfrc.assign(np.ascontiguousarray(xfrc.transpose(1, 0, 2, 3)))
            d = self.d
            for j in range(k):
                wp.copy(d.ctrl, self._in_ctrl[j])
                wp.copy(d.eq_active, self._in_eq[j])
                wp.copy(d.xfrc_applied, self._in_xfrc[j])
                mjw.step(self.m, d)
                wp.copy(self._out_qpos[j], d.qpos)
                wp.copy(self._out_qvel[j], d.qvel)
                if m.nsensordata:
                    wp.copy(self._out_sens[j], d.sensordata)
            qpos = self._out_qpos.numpy()[:, slots].transpose(1, 0, 2).astype(float)
            qvel = self._out_qvel.numpy()[:, slots].transpose(1, 0, 2).astype(float)
            sens = self._out_sens.numpy()[:, slots, :m.nsensordata].transpose(1, 0, 2).astype(float)
            overflow = self._host("overflow")[slots].copy()
            self._set_rows("overflow", slots, 0)
            if kept is not None:
                self._put(others, kept)
        warning = np.full(n, "", dtype=object)
        finite = np.isfinite(qpos).all(axis=(1, 2)) & np.isfinite(qvel).all(axis=(1, 2))
        warning[~finite] = NAN_WARNING
        for bits, name in _OVERFLOW[::-1]:  # the first listed wins
            warning[(overflow & bits) != 0] = name
        self._park(slots[~finite])  # the labeller ends them; a NaN world would only cost solver time
        return Trace(qpos=qpos, qvel=qvel, sensordata=sens, warning=warning)

    def _get(self, worlds: np.ndarray, fields: tuple[str, ...]) -> dict[str, np.ndarray]:
        """Host copies of rows ``worlds`` of the data fields ``fields`` (those the model has)."""
        return {f: self._host(f)[worlds].copy() for f in fields
                if getattr(self.d, f, None) is not None and getattr(self.d, f).size}

    def _put(self, worlds: np.ndarray, rows: dict[str, np.ndarray]) -> None:
        for f, v in rows.items():
            self._set_rows(f, worlds, v)

    def snapshot(self, slots: np.ndarray) -> Any:
        slots = np.asarray(slots, dtype=np.int64)
        with wp.ScopedDevice(self.device):
            snap = self._get(slots, _STATE)
        snap["_ctrl"] = self._ctrl[slots].copy()
        return snap

    def snapshot_at(self, slot: int, trace: Trace, row: int, k: int) -> Any:
        # the chunk's end, with the positions, velocities and time of step k and no solver
        # warm start (the scene's actuators have no activation state)
        snap = self.snapshot(np.array([slot]))
        snap["qpos"][0] = trace.qpos[row, k]
        snap["qvel"][0] = trace.qvel[row, k]
        if "qacc_warmstart" in snap:
            snap["qacc_warmstart"][0] = 0.0
        if "time" in snap:
            snap["time"][0] -= (trace.qpos.shape[1] - 1 - k) * float(self.model.opt.timestep)
        return snap

    def restore(self, slots: np.ndarray, snapshot: Any) -> None:
        slots = np.asarray(slots, dtype=np.int64)
        with wp.ScopedDevice(self.device):
            self._put(slots, {f: v for f, v in snapshot.items() if f != "_ctrl"})
            self._set_rows("overflow", slots, 0)
        self._ctrl[slots] = snapshot["_ctrl"]
        self._active[slots] = True

    def close(self) -> None:
        self.d = None
        self.m = None
