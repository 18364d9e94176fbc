"""mgg: physics-labelled grasp datasets for many robot grippers, built in MuJoCo.

The public Python API (imported lazily: ``import mgg`` loads neither MuJoCo nor h5py)::

    import mgg

    cfg = mgg.load_config("quick", planner__num_candidates=50)  # a name, a TOML file or a Config
    mgg.run(cfg, "runs/mine")             # every stage; mgg.stages: run, generate, label, transfer
    ds = mgg.load_run("runs/mine", stage="label")           # a GraspDataset
    shard = mgg.load_shard("runs/mine/label/franka/mug.h5")  # one shard, read whole
    mgg.shard_config("runs/mine/label/franka/mug.h5")        # the config it was made with
    franka = mgg.gripper("franka")                          # .load_model(), .T_palm_in_base
    mug = mgg.load_object("mug")                            # .mesh, .parts, .mass
    r = mgg.replay("runs/mine/label/franka/mug.h5", 0)      # re-simulate one grasp
    res = mgg.label_grasps(franka, mug, palm_poses, joints, cfg)  # label any grasps

Functions live in :mod:`mgg.api`, the loader in :mod:`mgg.data`.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

#: public name -> module it lives in (imported on first use)
_LAZY = {
    "load_config": "mgg.api", "run": "mgg.api", "load_run": "mgg.api", "load_shard": "mgg.api",
    "shard_config": "mgg.api", "gripper": "mgg.api", "list_grippers": "mgg.api",
    "load_object": "mgg.api", "list_objects": "mgg.api", "replay": "mgg.api", "Replay": "mgg.api",
    "shard_scene": "mgg.api", "GraspDataset": "mgg.data", "collate": "mgg.data",
    "label_grasps": "mgg.pipeline.label",
}
#: submodules reachable as attributes before their first import (``mgg.stages.transfer``;
#: ``mgg.transfer`` is the package of the transfer stage's internals)
_SUBMODULES = ("stages", "data", "api")

__all__ = ["__version__", "stages", *_LAZY]


def __getattr__(name: str) -> Any:
    import importlib

    if name in _SUBMODULES:
        return importlib.import_module(f"mgg.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mgg' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))
