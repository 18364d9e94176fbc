"""What a command runs into one output folder: its stages, its pairs and where their inputs are.

``mgg run`` plans every stage over the configured grippers and objects (:func:`plan_run`);
``mgg generate``, ``label`` and ``transfer`` plan one stage each (:func:`plan_generate`,
:func:`plan_label`, :func:`plan_transfer`). The scheduler (:mod:`mgg.pipeline.scheduler`) runs
any plan the same way.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

from mgg.config import Config
from mgg.errors import ConfigError, MggError, ObjectSetError

if TYPE_CHECKING:
    from mgg.objects.loaders import ObjectSource

#: the stages whose tasks the scheduler runs, in pipeline order (then ``stats``, in the driver)
STAGES = ("objects", "generate", "label", "transfer")


@dataclass(frozen=True)
class RunPlan:
    """Stages to run, over which (gripper, object) pairs, from which inputs (names resolved).

    ``pairs``: (gripper, object id) of the generate and label stages; ``targets`` x
    ``object_ids``: the transfer stage's pairs; ``sources``: the objects the objects and
    generate stages prepare (sorted by id). ``generate_shards``: where label reads each pair's
    generate shard (default: the output folder's); ``label_dir``: where transfer reads label
    shards (default: the output folder).
    """

    stages: tuple[str, ...]
    pairs: tuple[tuple[str, str], ...] = ()
    targets: tuple[str, ...] = ()
    object_ids: tuple[str, ...] = ()
    sources: tuple[ObjectSource, ...] = ()
    generate_shards: Mapping[tuple[str, str], str] = field(default_factory=dict)
    label_dir: str = ""

    def __post_init__(self) -> None:
        unknown = [s for s in self.stages if s not in STAGES]
        if unknown:
            raise ValueError(f"unknown stage {unknown[0]!r}; allowed: {', '.join(STAGES)}")
        object.__setattr__(self, "generate_shards", MappingProxyType(dict(self.generate_shards)))

    @property
    def grippers(self) -> tuple[str, ...]:
        """The grippers of the generate and label pairs, in order, each once."""
        return tuple(dict.fromkeys(g for g, _ in self.pairs))

    def totals(self) -> dict[str, int]:
        """Tasks per stage (0 for stages not run)."""
        n = {"objects": len(self.sources), "generate": len(self.pairs), "label": len(self.pairs),
             "transfer": len(self.targets) * len(self.object_ids)}
        return {s: (n[s] if s in self.stages else 0) for s in STAGES}


def _grid(grippers: Iterable[str], object_ids: Iterable[str]) -> tuple[tuple[str, str], ...]:
    ids = tuple(object_ids)
    return tuple((g, o) for o in ids for g in grippers)


def plan_run(cfg: Config) -> RunPlan:
    """Every stage over ``cfg.run``'s grippers and objects (names resolved and checked)."""
    from mgg.grippers.registry import resolve_gripper_names
    from mgg.objects.loaders import list_objects, read_id_file, select_objects

    grippers = resolve_gripper_names(cfg.run.grippers)
    if len(set(grippers)) != len(grippers):
        raise ConfigError(f"run.grippers = {list(grippers)} names a gripper twice")
    targets = resolve_gripper_names(cfg.transfer.targets) if cfg.transfer.targets else grippers
    sources = list_objects(cfg.run.objects, cfg.run.object_format, cfg.objects.scale)
    wanted = tuple(cfg.run.object_ids)
    if cfg.run.object_ids_file:
        wanted = tuple(dict.fromkeys(wanted + read_id_file(cfg.run.object_ids_file)))
    if wanted:
        sources = select_objects(sources, wanted, cfg.run.objects)
    if not sources:
        raise ObjectSetError(cfg.run.objects, "holds no objects", "a folder of meshes")
    sources = sorted(sources, key=lambda s: s.id)
    ids = tuple(s.id for s in sources)
    return RunPlan(STAGES, _grid(grippers, ids), targets, ids, tuple(sources))


def plan_generate(grippers: Iterable[str], sources: Iterable[ObjectSource]) -> RunPlan:
    """The objects and generate stages for every (gripper, object) pair."""
    from mgg.grippers.registry import resolve_gripper_names

    names = tuple(dict.fromkeys(resolve_gripper_names(grippers)))
    srcs = sorted({s.id: s for s in sources}.values(), key=lambda s: s.id)
    if not names or not srcs:
        raise MggError("nothing to generate: give at least one gripper and one object")
    ids = tuple(s.id for s in srcs)
    return RunPlan(("objects", "generate"), _grid(names, ids), object_ids=ids, sources=tuple(srcs))


def plan_label(generate_shards: Mapping[tuple[str, str], str | os.PathLike]) -> RunPlan:
    """The label stage for the (gripper, object id) pairs of ``generate_shards``."""
    pairs = tuple(sorted(generate_shards, key=lambda p: (p[1], p[0])))
    ids = tuple(dict.fromkeys(o for _, o in pairs))
    return RunPlan(("label",), pairs, object_ids=ids,
                   generate_shards={p: str(generate_shards[p]) for p in pairs})


def plan_transfer(targets: Iterable[str], object_ids: Iterable[str],
                  label_dir: str | os.PathLike) -> RunPlan:
    """The transfer stage to every target for every object, from the label shards in ``label_dir``."""
    from mgg.grippers.registry import resolve_gripper_names

    return RunPlan(("transfer",), targets=tuple(dict.fromkeys(resolve_gripper_names(targets))),
                   object_ids=tuple(dict.fromkeys(object_ids)), label_dir=str(Path(label_dir)))
