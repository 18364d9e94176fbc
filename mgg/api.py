"""mgg from Python: the functions ``import mgg`` offers (see :mod:`mgg`, which imports them
lazily from here).

Everything here is a thin, documented entry to the pipeline's own parts: the same stage
functions the command line runs (one scheduler, resumable output folders), the same readers,
the same scene and fall-off test the labeller uses.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mgg.errors import MggError

if TYPE_CHECKING:  # pragma: no cover
    from mgg.config import Config
    from mgg.data import GraspDataset
    from mgg.grippers.model import Gripper
    from mgg.io.shards import ShardData
    from mgg.objects.prepare import PreparedObject
    from mgg.pipeline.run import RunResult
    from mgg.sim.results import GraspRow
    from mgg.sim.scene import Scene

#: [s] how long :func:`replay` keeps simulating after the test's verdict, so that a grasp that
#: fell is seen falling
AFTER_VERDICT = 0.2


# ---------------------------------------------------------------------------- configs, data


def load_config(name_or_path: Any = None, **overrides: Any) -> Config:
    """A run configuration: a name in the built-in ``configs/`` (``"quick"``, ``"default"``),
    a TOML file, a :class:`~mgg.config.Config` (returned as is), or None for the defaults;
    ``overrides`` as ``section__key=value`` (e.g. ``planner__num_candidates=8``)."""
    from mgg.config import Config, override
    from mgg.config import load_config as load

    cfg = name_or_path if isinstance(name_or_path, Config) else load(name_or_path)
    return override(cfg, **overrides) if overrides else cfg


def load_run(path: str | os.PathLike, stage: str | None = "label", **filters: Any) -> GraspDataset:
    """The grasps of a run folder (or any folder of shards) as a
    :class:`~mgg.data.GraspDataset` of one stage (``stage="all"`` mixes them); ``filters``:
    ``grippers``, ``objects``, ``min_fall_time``, ``fields``, ``object_info``."""
    from mgg.data import GraspDataset

    return GraspDataset(path, stage=stage, **filters)


def load_shard(path: str | os.PathLike, fields: Sequence[str] | None = None) -> ShardData:
    """One shard, checked and read whole (or only ``fields`` of its grasps)."""
    from mgg.io.shards import read_shard

    return read_shard(path, list(fields) if fields is not None else None)


def shard_config(path: str | os.PathLike) -> Config:
    """The resolved configuration a shard was made with (stored in the shard)."""
    from mgg.io.shards import shard_config as stored

    return stored(path)


def gripper(name_or_path: str | os.PathLike) -> Gripper:
    """A gripper by name (built-in or user) or folder: ``.load_model()`` gives its MuJoCo
    model, ``.T_palm_in_base`` its palm frame (4x4), ``.joint_names``, ``.open_q()``,
    ``.close_q()``, ``.spec`` the rest."""
    from mgg.grippers.registry import get_gripper

    return get_gripper(name_or_path)


def list_grippers() -> list[str]:
    """Every gripper the registry finds (built-in first, in the paper's order)."""
    from mgg.grippers.registry import list_grippers

    return list_grippers()


def load_object(object_id: str, set_spec: str | os.PathLike = "builtin",
                cfg: Any = None) -> PreparedObject:
    """An object by id from a set (``"builtin"`` or a folder of meshes), prepared as the
    pipeline prepares it (cached): ``.mesh`` (trimesh), ``.parts`` (convex parts), ``.mass``
    [kg], ``.com``, ``.inertia``, ``.source_path``."""
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    c = load_config(cfg)
    return prepare_object(find_object(object_id, set_spec, "auto", c.objects.scale), c.objects)


def list_objects(set_spec: str | os.PathLike = "builtin") -> list[str]:
    """The object ids of a set."""
    from mgg.objects.loaders import list_objects

    return [s.id for s in list_objects(set_spec)]


# ------------------------------------------------------------------------------ the stages


def _execute(cfg: Config, plan: Any, out: str | os.PathLike | None, progress: bool,
             reports: bool = False) -> RunResult:
    from mgg.pipeline.run import run_plan

    return run_plan(cfg, plan, out, progress=progress, reports=reports)


def run(cfg: Any = "quick", out: str | os.PathLike | None = None, *, jobs: int | None = None,
        progress: bool = False) -> RunResult:
    """The whole pipeline (objects, generate, label, transfer, stats) for a config into
    ``out`` (default ``output.dir``), as ``mgg run``; resumable. ``jobs``: worker processes
    (0 = every core)."""
    from mgg.pipeline.plan import plan_run

    c = load_config(cfg, executor__jobs=jobs)
    return _execute(c, plan_run(c), out, progress, reports=True)


def generate(cfg: Any = None, out: str | os.PathLike | None = None, *,
             grippers: Iterable[str] | None = None, objects: Iterable[str] | None = None,
             jobs: int | None = None, progress: bool = False) -> RunResult:
    """Candidate grasps for every (gripper, object) pair (default: the config's
    ``run.grippers`` and objects) into ``out/generate/``, as ``mgg generate``."""
    from mgg.objects.loaders import list_objects, select_objects
    from mgg.pipeline.plan import plan_generate

    c = load_config(cfg, executor__jobs=jobs)
    sources = list_objects(c.run.objects, c.run.object_format, c.objects.scale)
    ids = tuple(objects) if objects is not None else c.run.object_ids
    if ids:
        sources = select_objects(sources, ids, c.run.objects)
    plan = plan_generate(tuple(grippers) if grippers is not None else c.run.grippers, sources)
    return _execute(c, plan, out, progress)


def label(generate_dir: str | os.PathLike, out: str | os.PathLike | None = None, *,
          cfg: Any = None, jobs: int | None = None, progress: bool = False) -> RunResult:
    """The fall-off (and disturbance) test of every candidate under ``generate_dir`` (a run
    folder, its ``generate/`` or one shard) into ``out/label/`` (default: ``generate_dir``),
    as ``mgg label``; ``cfg`` defaults to the configuration stored in the generate shards."""
    from mgg.io.shards import open_checked
    from mgg.pipeline.label import find_generate_shards
    from mgg.pipeline.plan import plan_label

    src = Path(generate_dir)
    pairs = {}
    for p in find_generate_shards(src):
        with open_checked(p) as f:
            if str(f.attrs["stage"]) == "generate":
                pairs[(str(f.attrs["gripper"]), str(f.attrs["object_id"]))] = p
    if not pairs:
        raise MggError(f"{src}: no generate shards; run mgg.generate first")
    c = load_config(cfg if cfg is not None else _stored_or_default(next(iter(pairs.values()))),
               executor__jobs=jobs)
    return _execute(c, plan_label(pairs), out if out is not None else src, progress)


def transfer(label_dir: str | os.PathLike, out: str | os.PathLike | None = None, *,
             cfg: Any = None, targets: Iterable[str] | None = None,
             objects: Iterable[str] | None = None, jobs: int | None = None,
             progress: bool = False) -> RunResult:
    """Move the successful grasps of the label shards under ``label_dir`` to every target
    gripper (default: the sources) and label them, into ``out/transfer/`` (default
    ``label_dir``), as ``mgg transfer``; ``cfg`` defaults to the configuration stored in the
    label shards."""
    from mgg.pipeline.plan import plan_transfer
    from mgg.transfer.sampling import find_label_shards

    shards = find_label_shards(label_dir)
    if not shards:
        raise MggError(f"{label_dir}: no label shards; run mgg.label first")
    c = load_config(cfg if cfg is not None else _stored_or_default(next(iter(shards.values()))),
               executor__jobs=jobs)
    names = tuple(targets) if targets is not None else (c.transfer.targets
                                                        or tuple(sorted({g for g, _ in shards})))
    ids = tuple(objects) if objects is not None else tuple(sorted({o for _, o in shards}))
    plan = plan_transfer(names, ids, label_dir)
    return _execute(c, plan, out if out is not None else label_dir, progress)


# ---------------------------------------------------------------------------------- replay


@dataclass
class Replay:
    """One grasp re-simulated (:func:`replay`).

    ``result``: what the test gives now (``status``, ``fall_time``, ... of
    :class:`~mgg.sim.results.GraspRow`); ``stored``: the shard's row (its label fields);
    ``start``: the scene's ``qpos`` at the start (the grasp's joints, or the open pose in
    transfer), object held; ``end``: ``qpos`` at the end of the test (a few steps past the
    verdict); ``after``: ``qpos`` every ``dt`` for ``after_time`` seconds more (the fingers
    keep their closing targets, gravity acts), so a fall is seen; ``contacts_end``,
    ``contacts_start``, ``contacts_after``: (K, 3) gripper-object contact points [m, world]
    in the ``end`` state, at the start and at the last ``after`` state.
    """

    scene: Scene
    mode: str
    index: int
    result: GraspRow
    stored: dict[str, Any]
    start: np.ndarray
    end: np.ndarray
    after: np.ndarray
    dt: float
    contacts_end: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contacts_start: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contacts_after: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def after_time(self) -> float:
        return float(len(self.after) * self.dt)


def shard_scene(shard: str | os.PathLike, cfg: Any = None,
                allow_mesh_change: bool = False) -> tuple[ShardData, Scene]:
    """A shard and the labelling scene of its pair (its gripper, its recorded object, its
    configuration's simulation settings unless ``cfg`` is given). An object whose mesh
    changed since the shard was made is refused unless ``allow_mesh_change``."""
    from mgg.grippers.registry import get_gripper
    from mgg.pipeline.label import shard_object
    from mgg.sim.scene import build_scene

    s = load_shard(shard)
    c = load_config(cfg) if cfg is not None else _stored_or_default(shard)
    if allow_mesh_change:
        c = load_config(c, run__allow_mesh_change=True)
    obj = shard_object(s.object, c, shard)
    return s, build_scene(get_gripper(s.gripper), obj, c.simulation)


def _stored_or_default(shard: str | os.PathLike) -> Config:
    from mgg.config import load_config, override
    from mgg.errors import ShardError

    try:  # a shard stores a task's single-threaded executor: use every core
        return override(shard_config(shard), executor__jobs=0)
    except ShardError:  # a shard of an older mgg, or written by hand
        return load_config(None)


def grasp_row(s: ShardData, rank: int | None = None, index: int | None = None) -> int:
    """The row of a shard's grasp given by ``rank`` (label shards; 0 = best) or ``index``."""
    n = s.num_grasps
    if rank is not None and index is not None:
        raise MggError("give a rank or an index, not both")
    if rank is not None:
        if "rank" not in s.grasps:
            raise MggError(f"a {s.stage} shard has no ranks; give an index (0..{n - 1})")
        rows = np.flatnonzero(np.asarray(s.grasps["rank"]) == rank)
        if rows.size == 0:
            raise MggError(f"rank {rank} is out of range; allowed: 0..{n - 1}")
        return int(rows[0])
    i = 0 if index is None else int(index)
    if not 0 <= i < n:
        raise MggError(f"index {i} is out of range; allowed: 0..{n - 1}")
    return i


def replay(shard: str | os.PathLike, index: int | None = None, *, rank: int | None = None,
           after_time: float = AFTER_VERDICT, scene: Scene | None = None,
           allow_mesh_change: bool = False) -> Replay:
    """Re-simulate one grasp of a shard (row ``index``, or the grasp of ``rank``) with the
    labeller's fall-off test in the shard's own configuration, and ``after_time`` seconds
    past the verdict. A label shard's grasp starts from its joints, a transfer shard's from
    the open pose (the transfer controller)."""
    if scene is None:
        s, scene = shard_scene(shard, allow_mesh_change=allow_mesh_change)
    else:
        s = load_shard(shard)
    i = grasp_row(s, rank, index)
    mode = "transfer" if s.stage == "transfer" else "label"
    r = replay_grasp(scene, s.grasps["pose"][i], s.grasps["joints"][i], mode, after_time)
    r.index = i
    r.stored = {k: (v[i] if np.ndim(v) else v) for k, v in s.grasps.items()}
    return r


def replay_grasp(scene: Scene, palm_pose_in_object: np.ndarray, joints: np.ndarray | None,
                 mode: str = "label", after_time: float = AFTER_VERDICT) -> Replay:
    """Re-simulate one grasp given by its palm pose in the object frame and joints in a
    scene (:func:`shard_scene`, or :func:`mgg.sim.scene.build_scene`)."""
    import mujoco

    from mgg.sim.controller import initial_joints, set_start_state
    from mgg.sim.falloff import simulate_grasp

    pose = np.asarray(palm_pose_in_object, dtype=float)
    q = None if joints is None else np.asarray(joints, dtype=float)
    m = scene.model
    data = mujoco.MjData(m)
    q0 = initial_joints(scene, q, mode)
    set_start_state(scene, data, q0, scene.object_start_pose(pose))
    mujoco.mj_forward(m, data)
    start = data.qpos.copy()
    contacts_start = contact_points(scene, data)
    result = simulate_grasp(scene, data, pose, q, mode)
    mujoco.mj_forward(m, data)
    end = data.qpos.copy()
    contacts = contact_points(scene, data)
    # a grasp that starts too deep in the object is not simulated: nothing to show after it
    wait = 0.0 if result.status == "penetrating" else after_time
    after = continue_after_verdict(scene, data, q0, mode, wait)
    mujoco.mj_forward(m, data)
    return Replay(scene, mode, -1, result, {}, start, end, after, float(m.opt.timestep),
                  contacts, contacts_start, contact_points(scene, data))


def record_test(scene: Scene, palm_pose_in_object: np.ndarray, joints: np.ndarray | None,
                mode: str = "label", after_time: float = AFTER_VERDICT
                ) -> tuple[GraspRow, np.ndarray, int]:
    """The fall-off test of one grasp as the labeller runs it, recorded: (its result, ``qpos``
    at every simulation step from the start to the verdict and then ``after_time`` seconds
    past it, the number of steps up to the verdict). A grasp not simulated (penetrating)
    gives its start state alone."""
    import mujoco

    from mgg.sim.controller import initial_joints, set_start_state
    from mgg.sim.labeller import Labeller

    frames: list[np.ndarray] = []
    last_qvel: list[np.ndarray] = []

    class _Recording(Labeller):
        def _advance(self, act, steps, tr):  # every chunk the backend stepped, slot 0
            frames.append(np.array(tr.qpos[0]))
            last_qvel[:] = [np.array(tr.qvel[0, -1])]
            super()._advance(act, steps, tr)

    pose = np.asarray(palm_pose_in_object, dtype=float)
    q = None if joints is None else np.asarray(joints, dtype=float)
    lab = _Recording(scene, mode, None, "mujoco", jobs=1, batch=1)
    result = lab.run(pose[None], None if q is None else q[None]).row(0)
    m = scene.model
    data = mujoco.MjData(m)
    q0 = initial_joints(scene, q, mode)
    set_start_state(scene, data, q0, scene.object_start_pose(pose))
    mujoco.mj_forward(m, data)
    test = np.concatenate([data.qpos[None].copy(), *frames]) if frames else data.qpos[None].copy()
    if result.status == "penetrating" or not frames:
        return result, test, len(test)
    data.qpos[:] = test[-1]
    data.qvel[:] = last_qvel[0]
    mujoco.mj_forward(m, data)
    after = continue_after_verdict(scene, data, q0, mode, after_time)
    return result, np.concatenate([test, after]), len(test)


def contact_points(scene: Scene, data: Any) -> np.ndarray:
    """(K, 3) world positions of the contacts between the gripper and the object."""
    pts = []
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if (scene.geom_gripper[g1] and scene.geom_object[g2]) or \
                (scene.geom_gripper[g2] and scene.geom_object[g1]):
            pts.append(np.array(c.pos, dtype=float))
    return np.array(pts).reshape(-1, 3)


def continue_after_verdict(scene: Scene, data: Any, q0: np.ndarray, mode: str,
                           seconds: float) -> np.ndarray:
    """Step ``data`` on for ``seconds`` under gravity, the weld off, the fingers held at their
    closing targets (in transfer, a ``hold`` joint at where it is); (steps, nq) ``qpos``."""
    import mujoco

    from mgg.sim.controller import closing_ctrl

    m = scene.model
    ctrl = closing_ctrl(scene, q0)
    if mode == "label" and scene.squeeze_reach is not None:  # pressing on from where it is
        ctrl = closing_ctrl(scene, data.qpos[scene.joint_qpos], squeeze=True)
    if mode == "transfer":
        q = data.qpos[scene.joint_qpos]
        held = np.asarray(scene.hold_after_contact, dtype=bool)[scene.act_joint]
        ctrl = np.where(held, q[scene.act_joint], ctrl)
    data.ctrl[:] = ctrl
    data.eq_active[scene.hold_eq] = 0
    if scene.float_eq >= 0:
        data.eq_active[scene.float_eq] = 0
    data.xfrc_applied[:] = 0.0
    n = max(0, int(round(seconds / m.opt.timestep)))
    out = np.empty((n, m.nq))
    for k in range(n):
        mujoco.mj_step(m, data)
        out[k] = data.qpos
    return out
