"""Seeded sampling of successful source grasps from label shards.

A source grasp is successful when its fall time is at least ``cfg.transfer.min_fall_time`` and
its status is ``held`` or ``fell`` (no_contact and unstable rows never qualify). Up to
``cfg.transfer.per_pair`` of them are drawn without replacement per (object, source gripper),
with a generator from ``derive_rng(cfg.run.seed, "transfer", object_id, source_gripper)``, so the
sample does not depend on which targets are run, in which order, or in which process.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgg.config import Config
from mgg.errors import ShardError
from mgg.grippers.registry import PAPER_ORDER, gripper_order  # noqa: F401 (re-exported: its home is the registry)
from mgg.io.shards import read_shard
from mgg.seeding import derive_rng

log = logging.getLogger(__name__)

#: statuses a successful source grasp may have
SUCCESS_STATUSES = ("held", "fell")
#: fall times are compared with this slack [s] (a held grasp stores the test time, 3.0)
FALL_TIME_SLACK = 1e-6


@dataclass(frozen=True)
class SourceGrasps:
    """The sampled successful grasps of one (source gripper, object) label shard.

    ``indices`` (K,) int64 rows in the label shard, ascending; ``palm_poses`` (K, 7) [m] and unit
    quaternion (w, x, y, z) of the source palm frame in the object frame; ``joints`` (K, J) the
    grasps' joints (the source gripper's order); ``num_successful`` and
    ``num_grasps`` count the whole shard.
    """

    source_gripper: str
    object_id: str
    path: Path
    indices: np.ndarray
    palm_poses: np.ndarray
    fall_time: np.ndarray
    joints: np.ndarray  # (K, J) the source grasps' joint values, in the source gripper's order
    num_successful: int
    num_grasps: int

    def __len__(self) -> int:
        return int(len(self.indices))


def successful_mask(fall_time: np.ndarray, status: np.ndarray | None, min_fall_time: float) -> np.ndarray:
    """(N,) bool: rows that count as successful source grasps."""
    ft = np.asarray(fall_time, dtype=float)
    ok = np.isfinite(ft) & (ft >= min_fall_time - FALL_TIME_SLACK)
    if status is not None:
        ok &= np.isin(np.asarray(status, dtype=str), SUCCESS_STATUSES)
    return ok


def sample_indices(mask: np.ndarray, per_pair: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``per_pair`` indices of True rows of ``mask``, drawn without replacement, ascending."""
    rows = np.flatnonzero(np.asarray(mask, dtype=bool))
    if len(rows) > per_pair:
        rows = np.sort(rng.choice(rows, size=per_pair, replace=False))
    return rows.astype(np.int64)


def sample_label_shard(path: str | os.PathLike, cfg: Config) -> SourceGrasps:
    """The seeded sample of successful grasps of one label shard."""
    path = Path(path)
    data = read_shard(path, fields=["pose", "joints", "fall_time", "status"])
    if data.stage != "label":
        raise ShardError(f"{path}: stage {data.stage!r}; transfer samples from label shards only")
    mask = successful_mask(data.grasps["fall_time"], data.grasps["status"], cfg.transfer.min_fall_time)
    rng = derive_rng(cfg.run.seed, "transfer", data.object_id, data.gripper)
    idx = sample_indices(mask, cfg.transfer.per_pair, rng)
    log.debug("%s/%s: %d of %d successful grasps sampled (%d rows)", data.gripper, data.object_id,
              len(idx), int(mask.sum()), data.num_grasps)
    return SourceGrasps(source_gripper=data.gripper, object_id=data.object_id, path=path,
                        indices=idx, palm_poses=np.asarray(data.grasps["pose"], float)[idx],
                        fall_time=np.asarray(data.grasps["fall_time"], float)[idx],
                        joints=np.asarray(data.grasps["joints"], float)[idx].reshape(len(idx), -1),
                        num_successful=int(mask.sum()), num_grasps=data.num_grasps)


def label_root(label_dir: str | os.PathLike) -> Path:
    """The folder holding ``<gripper>/<object>.h5`` label shards: ``label_dir/label`` if it
    exists (a run folder), else ``label_dir`` itself."""
    p = Path(label_dir)
    if (p / "label").is_dir():
        return p / "label"
    if not p.is_dir():
        raise ShardError(f"{p}: no such folder; give a run folder (with label/) or its label/ folder")
    return p


def find_label_shards(label_dir: str | os.PathLike) -> dict[tuple[str, str], Path]:
    """{(source gripper, object id): shard path} for every label shard under ``label_dir``."""
    root = label_root(label_dir)
    out: dict[tuple[str, str], Path] = {}
    for gdir in sorted(x for x in root.iterdir() if x.is_dir()):
        for shard in sorted(gdir.glob("*.h5")):
            if not shard.name.startswith("."):
                out[(gdir.name, shard.stem)] = shard
    return out
