"""The label stage: every candidate of a generate shard put through the fall-off test.

``label_pair(generate_shard, cfg, out_dir)`` reads one (gripper, object) generate shard,
builds the pair's scene once (:mod:`mgg.sim.scene`), tests every candidate with the
labelling controller (:mod:`mgg.sim.falloff`) in ``cfg.executor.jobs`` threads, ranks them
by fall time and writes a label shard that carries the generate fields too, so it stands
alone. An existing complete label shard is kept and its path returned.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from mgg.config import Config
from mgg.errors import MeshChanged, MggError, ShardError
from mgg.io import schema
from mgg.io.shards import ShardData, is_complete, read_shard, shard_path, write_shard
from mgg.objects.prepare import recorded_object

log = logging.getLogger(__name__)


def rank_by_fall_time(fall_time: np.ndarray, slip_time: np.ndarray,
                      robustness: np.ndarray | None = None) -> np.ndarray:
    """(N,) rank of each grasp, 0 = best: longest fall time, then the highest robustness
    (the disturbance test's smallest held force), then never slipped, then latest slip.

    Ties keep the candidates' order, so ranks are deterministic.
    """
    fall = np.asarray(fall_time, dtype=float)
    slip = np.asarray(slip_time, dtype=float)
    rob = np.zeros(len(fall)) if robustness is None else np.asarray(robustness, dtype=float)
    never = slip < 0
    # lexsort: last key is primary
    order = np.lexsort((np.arange(len(fall)), -np.where(never, np.inf, slip), ~never, -rob, -fall))
    rank = np.empty(len(fall), dtype=np.int64)
    rank[order] = np.arange(len(fall))
    return rank


def simulation_attrs(cfg: Config) -> dict[str, Any]:
    """The settings that produced a label or transfer shard's outcomes, as shard attributes."""
    sim, dist = cfg.simulation, cfg.disturbance
    attrs: dict[str, Any] = {"physics_dt": float(sim.timestep)}
    for k in ("backend", "cone", "pyramid_friction", "solver", "integrator", "iterations", "noslip_iterations",
              "impratio", "condim", "multiccd", "gravity", "test_time", "settle_time",
              "rest_time", "steady_time", "balance_time", "float_inertia", "max_penetration", "contact_mass",
              "transfer_release"):
        v = getattr(sim, k)
        attrs[f"sim_{k}"] = v if isinstance(v, str) else (int(v) if isinstance(v, (bool, int)) else float(v))
    attrs["disturbance_enabled"] = int(dist.enabled)
    attrs["disturbance_rate"] = float(dist.rate)
    attrs["disturbance_cap"] = float(dist.cap)
    attrs["disturbance_onset"] = str(dist.onset)
    attrs["disturbance_onset_momentum"] = float(dist.onset_momentum)
    attrs["disturbance_hold_time"] = float(dist.hold_time)
    return attrs


def label_grasps(gripper: Any, obj: Any, palm_poses: np.ndarray, joints: np.ndarray | None,
                 cfg: Config, mode: str = "label", jobs: int = 1,
                 friction: float | None = None, progress: Any = None):
    """Build the pair's scene and test grasps: a :class:`mgg.sim.results.LabelResults`.

    mode "label" starts from ``joints`` (N, J); "transfer" starts open (``joints`` unused).
    jobs: simulation threads (0 = every core). 1 by default: executors already run one
    stage task per core.
    """
    from mgg.sim.labeller import label_batch
    from mgg.sim.scene import build_scene

    scene = build_scene(gripper, obj, cfg.simulation, friction=friction)
    return label_batch(scene, palm_poses, joints, mode=mode, jobs=jobs, progress=progress,
                       disturbance=cfg.disturbance)


def label_pair(generate_shard_path: str | os.PathLike, cfg: Config, out_dir: str | os.PathLike,
               jobs: int | None = None, progress: Any = None) -> Path:
    """Label every candidate of one generate shard; the label shard's path.

    The shard goes to ``out_dir/label/<gripper>/<object>.h5``; an existing complete one is
    returned untouched (resumable runs). jobs: simulation threads for this pair (0 = every
    core; None: ``simulation.threads``, 1 by default, since executors run one pair per core).
    """
    jobs = cfg.simulation.threads if jobs is None else jobs
    from mgg.grippers.registry import get_gripper

    gen = read_shard(generate_shard_path)
    if gen.stage != "generate":
        raise ShardError(f"{generate_shard_path}: a {gen.stage!r} shard; label needs a generate shard")
    out = shard_path(out_dir, "label", gen.gripper, gen.object_id)
    if out.exists() and is_complete(out):
        log.info("label %s/%s: %s exists, skipped", gen.gripper, gen.object_id, out)
        return out

    gripper = get_gripper(gen.gripper)
    if list(gripper.joint_names) != list(gen.joint_names):
        raise ShardError(f"{generate_shard_path}: joint names {gen.joint_names} differ from gripper "
                         f"{gripper.name!r}'s {list(gripper.joint_names)}; regenerate the shard")
    if gen.gripper_info.get("model_hash") not in (None, gripper.model_hash):
        log.warning("label %s/%s: gripper model changed since generate (hash %s, now %s)",
                    gen.gripper, gen.object_id, gen.gripper_info.get("model_hash"),
                    gripper.model_hash)
    obj = shard_object(gen.object, cfg, generate_shard_path)

    n = gen.num_grasps
    t0 = time.perf_counter()
    res = label_grasps(gripper, obj, gen.grasps["pose"], gen.grasps["joints"], cfg, "label",
                       jobs, progress=progress)
    wall = time.perf_counter() - t0

    grasps = {f.name: gen.grasps[f.name] for f in schema.REQUIRED["generate"]}
    grasps_from_label = {f.name for f in schema.LABEL_RESULTS}
    for k, v in gen.grasps.items():  # extra generate fields travel along with their units
        grasps.setdefault(k, v)
    grasps.update(res.as_fields())
    grasps["rank"] = rank_by_fall_time(res.fall_time, res.slip_time, res.robustness)
    units = {k: u for k, u in gen.units.items() if k in grasps and k not in grasps_from_label}
    counts = {s: int(np.sum(res.status == s)) for s in schema.STATUSES}
    log.info("label %s/%s: %d grasps in %.1f s (%s)", gen.gripper, gen.object_id, n, wall,
             ", ".join(f"{k} {v}" for k, v in counts.items()))
    attrs = dict(gen.attrs)
    attrs.update(simulation_attrs(cfg))
    attrs.update({"label_runtime_s": float(wall), "label_jobs": int(res.jobs),
                  "generate_shard": schema.portable_path(generate_shard_path, out_dir), "friction": float(obj.friction)})
    # the object as simulated (the label config's density and friction), not as generated
    record = dict(gen.object)
    record.update(obj.record())
    data = ShardData(stage="label", gripper=gen.gripper, object_id=gen.object_id,
                     joint_names=list(gen.joint_names), joint_units=list(gen.joint_units),
                     grasps=grasps, object=record, gripper_info=dict(gen.gripper_info),
                     seed=gen.seed, config=cfg.to_shard_toml(), units=units, attrs=attrs)
    return write_shard(out, data, compression=cfg.output.compression)


def check_recorded_mesh(record: dict[str, Any], cfg: Config, where: object) -> None:
    """Before preparing it: :class:`MeshChanged` if the mesh file a shard's ``object/`` group
    names is there but its content hash is not the recorded one (unless
    ``run.allow_mesh_change``). The mesh is found as :func:`recorded_object` finds it."""
    from mgg.objects.cache import file_hash
    from mgg.objects.loaders import find_object

    want = str(record.get("content_hash") or "")
    if not want or cfg.run.allow_mesh_change:
        return
    path = Path(str(record.get("source_file", "")))
    if not (path.is_absolute() and path.is_file()):  # found in the run's set, as the stage will
        try:
            path = find_object(str(record.get("id", "")), cfg.run.objects, cfg.run.object_format).path
        except MggError:
            return  # the stage says why it cannot find it
    found = file_hash(path)
    if found != want:
        raise MeshChanged(str(record.get("id", "")), path, found, want, where)


def shard_object(record: dict[str, Any], cfg: Config, where: object):
    """The prepared object a shard's ``object/`` group describes (label, transfer and show
    simulate this one): :class:`MeshChanged` if its mesh is not the one the shard (``where``)
    was made with, unless ``cfg.run.allow_mesh_change``."""
    check_recorded_mesh(record, cfg, where)
    obj = recorded_object(record, cfg.objects, cfg.run.objects, cfg.run.object_format)
    want = str(record.get("content_hash") or "")
    if want and obj.source_hash != want and not cfg.run.allow_mesh_change:
        raise MeshChanged(obj.id, obj.source_path, obj.source_hash, want, where)
    return obj


def find_generate_shards(root: str | os.PathLike) -> list[Path]:
    """Generate shards under ``root``: a run folder (``root/generate/...``), a generate folder,
    a gripper folder of one, or a single shard file; sorted."""
    root = Path(root)
    if root.is_file():
        return [root]
    base = root / "generate" if (root / "generate").is_dir() else root
    return sorted(p for p in base.rglob("*.h5") if not p.name.startswith("."))
