"""The labeller's simulation backend: a small interface that steps a batch of grasp worlds.

The labeller (:mod:`mgg.sim.labeller`) holds every decision: which grasp is in which slot,
the phase of each, the controls of the next chunk of steps and the outcome rules. A backend
only keeps ``slots`` worlds of one scene and, for a chunk of K steps, applies the controls
it is given at every step and reports what happened at every step (:class:`Trace`). So a
backend that steps thousands of worlds at once (MuJoCo Warp on a GPU) plugs in without
touching the stages.

Backends are chosen by name (``simulation.backend``): ``mujoco`` (MuJoCo's C library: each
slot's state in an array row, chunks stepped by ``mujoco.rollout`` in threads with one MjData
per thread) and ``warp`` (MuJoCo Warp, the optional ``warp`` extra).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from mgg.errors import ConfigError, SimulationError

if TYPE_CHECKING:  # pragma: no cover
    from mgg.sim.scene import Scene

#: backend name -> "module:class", imported only when chosen
BACKENDS = {"mujoco": "mgg.sim.mujoco_backend:MujocoBackend",
            "warp": "mgg.sim.warp_backend:WarpBackend"}
#: the pip extra that brings each backend's packages
EXTRAS = {"warp": "warp"}
#: the object's constraint per step (``hold``): none, the hold weld, the float constraint
WELD_OFF, WELD_HOLD, WELD_EASE = 0, 1, 2


@dataclass
class Trace:
    """What a chunk of K steps did, per world (row i is ``slots[i]``) and step.

    qpos (n, K, nq) and qvel (n, K, nv) after each step; sensordata (n, K, nsensordata)
    after each step (the scene's contact sensors); warning (n,) str: "" or the name of a
    MuJoCo warning (bad qacc / qpos / qvel, full contact buffer) raised during the chunk.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    sensordata: np.ndarray
    warning: np.ndarray
    state: Any = None  # backend-specific per-step state (n, K, ...) for snapshot_at, or None


class Backend(ABC):
    """Steps ``slots`` worlds of one compiled scene, a chunk of steps at a time.

    Controls of a chunk, per world and step: ``ctrl`` (n, K, nu) actuator targets;
    ``hold`` (n, K) int: ``WELD_HOLD`` the scene's object weld active (the object held at its
    anchor), ``WELD_EASE`` its float constraint active (the object answers forces as if
    ``simulation.float_inertia`` times as heavy), ``WELD_OFF`` neither;
    ``force`` (n, K, 3) [N] world-frame force on the object's centre of mass. Every other
    equality of the model stays active.
    """

    name: ClassVar[str]

    def __init__(self, scene: Scene, slots: int, jobs: int = 1):
        self.scene = scene
        self.slots = int(slots)
        self.jobs = max(1, int(jobs))

    @abstractmethod
    def reset(self, slots: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """Start worlds ``slots`` at ``qpos`` (n, nq), at rest, the object held by the weld at
        its pose in ``qpos``; returns their sensordata (n, nsensordata) at that state."""

    @abstractmethod
    def step(self, slots: np.ndarray, ctrl: np.ndarray, hold: np.ndarray,
             force: np.ndarray) -> Trace:
        """Step worlds ``slots`` K steps with the given per-step controls."""

    @abstractmethod
    def snapshot(self, slots: np.ndarray) -> Any:
        """The whole simulation state of worlds ``slots`` (for :meth:`restore`)."""

    @abstractmethod
    def restore(self, slots: np.ndarray, snapshot: Any) -> None:
        """Put worlds ``slots`` back in the state a :meth:`snapshot` of the same slots took."""

    @abstractmethod
    def snapshot_at(self, slot: int, trace: Trace, row: int, k: int) -> Any:
        """A snapshot (for :meth:`restore`) of world ``slot`` as it was after step ``k`` of
        the chunk whose ``trace`` (row ``row`` is this world) the last :meth:`step` returned:
        the same whatever the chunk's length, so a test that starts from it does not depend
        on where the chunk ended."""

    def close(self) -> None:  # noqa: B027  (optional: most backends hold nothing to release)
        """Release threads and device memory (the backend is not used after)."""


def make_backend(name: str, scene: Scene, slots: int, jobs: int = 1) -> Backend:
    """The backend called ``name`` for ``scene``; a clear error if it or its extra is missing."""
    if name not in BACKENDS:
        raise ConfigError(f"simulation.backend = {name!r} is not allowed; allowed: "
                          + ", ".join(repr(b) for b in BACKENDS))
    module, cls = BACKENDS[name].split(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        extra = EXTRAS.get(name)
        hint = f"; install it with pip install -e \".[{extra}]\"" if extra else ""
        raise SimulationError(f"simulation.backend = {name!r} cannot be loaded ({e}){hint}") from None
    return getattr(mod, cls)(scene, slots, jobs)
