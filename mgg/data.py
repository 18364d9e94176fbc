"""Reading a folder of shards from training code.

:class:`GraspDataset` indexes a run folder once (which shards, how many rows pass the filters)
and opens files lazily, one handle per file per process, so it works inside several PyTorch
``DataLoader`` worker processes: it holds no open HDF5 handle across ``fork`` or pickling.
No torch dependency: items are dicts of numpy arrays.

Grippers differ in the width of some fields (``joints``, ``contact_joints``,
``pregrasp_joints``: one column per joint; ``contact_distance``: one per virtual contact), so
rows of two grippers cannot be stacked as they are. Batches are therefore made of one gripper
each (:meth:`GraspDataset.batches`, :meth:`GraspDataset.batch_indices`, the default), or, when
asked (``pad=True``), of several grippers with such fields zero-padded to the widest and a
``<field>_mask`` (True where a value is real) beside each.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mgg.errors import ShardError, UnknownStage
from mgg.io import schema
from mgg.io.shards import open_checked

#: ``stage=ALL_STAGES`` keeps the shards of every stage together
ALL_STAGES = "all"
#: what every item and batch carries besides the grasp fields
META = ("gripper", "object_id", "stage", "row")
#: the object's fields an item carries with ``object_info=True`` (mesh path, scale, mass [kg])
OBJECT_INFO = ("object_mesh", "object_scale", "object_mass")
#: fields with an axis per joint or per virtual contact: their width is the gripper's, so with
#: ``pad=True`` they always come with a ``<field>_mask``
PER_GRIPPER = tuple(sorted({f.name for fs in schema.REQUIRED.values() for f in (*fs, *schema.CANDIDATE)
                            if "J" in f.shape or "C" in f.shape}))


@dataclass(frozen=True)
class ShardEntry:
    """One shard of the index: where it is, what it holds, which of its rows pass the filters."""

    path: Path
    stage: str
    gripper: str
    object_id: str
    joint_names: tuple[str, ...]
    rows: np.ndarray  # (n,) int64 row indices into the shard's grasps
    shapes: dict[str, tuple[int, ...]]  # grasp field -> its trailing shape (after N)
    object_mesh: str  # the object's mesh file as recorded in the shard ("" if none)
    object_scale: float
    object_mass: float  # [kg]


def _stack(name: str, parts: list[np.ndarray], pad: bool, owners: list[str]) -> dict[str, np.ndarray]:
    """Concatenate per-shard (or per-item) arrays of one field; trailing shapes that differ are
    zero-padded with a ``<name>_mask`` when ``pad`` (and so is every :data:`PER_GRIPPER`
    field), refused otherwise."""
    shapes = {p.shape[1:] for p in parts}
    if len(shapes) <= 1 and not (pad and name in PER_GRIPPER and parts):
        return {name: np.concatenate(parts) if parts else np.empty(0)}
    if not pad or len({len(s) for s in shapes}) != 1 or parts[0].dtype.kind == "O":
        widths = ", ".join(sorted({f"{o} {p.shape[1:]}" for o, p in zip(owners, parts, strict=True)}))
        raise ShardError(f"field {name!r} differs in shape between grippers ({widths}); take one "
                         "gripper at a time (gripper=NAME, or batches by gripper) or pass pad=True "
                         f"for zero-padded arrays with a {name}_mask")
    full = tuple(max(s[i] for s in shapes) for i in range(len(next(iter(shapes)))))
    n = sum(len(p) for p in parts)
    data = np.zeros((n, *full), dtype=np.result_type(*parts))
    mask = np.zeros((n, *full), dtype=bool)
    at = 0
    for p in parts:
        index = (slice(at, at + len(p)), *(slice(0, w) for w in p.shape[1:]))
        data[index], mask[index] = p, True
        at += len(p)
    return {name: data, f"{name}_mask": mask}


def collate(items: Sequence[dict[str, Any]], pad: bool = False) -> dict[str, np.ndarray]:
    """Stack items (``GraspDataset[i]``) into one batch of arrays: a ``collate_fn`` for a
    PyTorch ``DataLoader``. Items of grippers whose fields differ in width need ``pad=True``
    (zero-padded, with ``<field>_mask``), or batches of one gripper
    (:meth:`GraspDataset.batch_indices`)."""
    if not items:
        raise ShardError("collate: no items")
    owners = [str(it.get("gripper", "")) for it in items]
    out: dict[str, np.ndarray] = {}
    for name in items[0]:
        values = [it[name] for it in items]
        if isinstance(values[0], str):
            out[name] = np.array(values, dtype=object)
            continue
        out.update(_stack(name, [np.asarray(v)[None] for v in values], pad, owners))
    return out


class GraspDataset(Sequence):
    """Grasps of every shard under ``root`` that match the filters.

    Args:
        root: a run folder (shards at ``<root>/<stage>/<gripper>/<object>.h5``) or any folder
            of shards (searched recursively).
        stage: "generate", "label" or "transfer"; ``"all"`` keeps every stage together. None
            takes the one stage the folder holds, and refuses a folder holding several (a
            generate and a label shard of a pair hold the same candidates).
        grippers, objects: keep only these names / ids (None keeps all).
        min_fall_time: [s] keep rows whose ``fall_time`` is at least this (label and transfer).
        fields: grasp fields returned by ``__getitem__``, :meth:`arrays` and :meth:`batches`
            (default: the fields every selected shard has).
        object_info: items and batches also carry ``object_mesh`` (the mesh file recorded in
            the shard, or the built-in set's if that moved), ``object_scale`` and
            ``object_mass`` [kg].
    """

    def __init__(self, root: str | os.PathLike, stage: str | None = None,
                 grippers: Sequence[str] | None = None, objects: Sequence[str] | None = None,
                 min_fall_time: float | None = None, fields: Sequence[str] | None = None,
                 object_info: bool = True):
        self.root = Path(root)
        if not self.root.is_dir():
            raise ShardError(f"{self.root}: no such folder of shards")
        if stage is not None and stage != ALL_STAGES and stage not in schema.STAGES:
            raise UnknownStage(stage, (*schema.STAGES, ALL_STAGES))
        entries = []
        for path in sorted(self.root.rglob("*.h5")):
            if path.name.startswith("."):
                continue
            entry = self._index_one(path, grippers, objects, min_fall_time)
            if entry is not None and len(entry.rows):
                entries.append(entry)
        stages = sorted({e.stage for e in entries})
        if stage is None and len(stages) > 1:
            raise ShardError(f"{self.root} holds shards of several stages ({', '.join(stages)}); "
                             f"pass stage= one of them, or stage={ALL_STAGES!r} to mix them")
        if stage not in (None, ALL_STAGES):
            entries = [e for e in entries if e.stage == stage]
        self.stage = stage if stage is not None else (stages[0] if stages else None)
        self.object_info = object_info
        self.entries: tuple[ShardEntry, ...] = tuple(entries)
        common = set.intersection(*(set(e.shapes) for e in entries)) if entries else set()
        if fields is not None:
            missing = sorted(set(fields) - common)
            if entries and missing:
                raise ShardError(f"field(s) {', '.join(missing)} not in every selected shard; "
                                 f"allowed: {', '.join(sorted(common))}")
            self.fields = tuple(fields)
        else:
            self.fields = tuple(sorted(common))
        counts = np.array([len(e.rows) for e in entries], dtype=np.int64)
        self._offsets = np.concatenate([[0], np.cumsum(counts)])
        self._handles: dict[int, Any] = {}
        self._pid = os.getpid()

    @staticmethod
    def _index_one(path, grippers, objects, min_fall_time) -> ShardEntry | None:
        with open_checked(path) as f:
            st = str(f.attrs["stage"])
            gr = str(f.attrs["gripper"])
            ob = str(f.attrs["object_id"])
            if (grippers is not None and gr not in grippers) or (objects is not None and ob not in objects):
                return None
            try:
                g = f["grasps"]
                n = int(g["pose"].shape[0])
                names = tuple(g["joint_names"].asstr()[:])
                shapes = {k: tuple(g[k].shape[1:]) for k in g.keys()
                          if k not in ("joint_names", "joint_units")}
                rows = np.arange(n, dtype=np.int64)
                if min_fall_time is not None:
                    if "fall_time" not in g:
                        return None
                    rows = np.flatnonzero(g["fall_time"][:] >= min_fall_time).astype(np.int64)
                obj = f["object"] if "object" in f else {}
                mesh = _object_mesh(ob, _scalar(obj, "source_file", ""))
                scale = float(_scalar(obj, "scale", 1.0))
                mass = float(_scalar(obj, "mass", float("nan")))
            except (KeyError, OSError) as e:
                raise ShardError(f"{path}: cannot index shard (truncated or corrupt?): {e}") from None
        return ShardEntry(path, st, gr, ob, names, rows, shapes, mesh, scale, mass)

    # -- pickling / fork safety -------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_handles"] = {}
        return state

    def _file(self, i: int):
        if self._pid != os.getpid():  # forked: never reuse the parent's handles
            self._handles = {}
            self._pid = os.getpid()
        f = self._handles.get(i)
        if f is None:
            f = open_checked(self.entries[i].path)
            self._handles[i] = f
        return f

    def close(self) -> None:
        """Close every file this process opened."""
        for f in self._handles.values():
            try:
                f.close()
            except Exception:  # noqa: BLE001 - closing a dead handle must not raise
                pass
        self._handles = {}

    def __del__(self):
        if getattr(self, "_pid", None) == os.getpid():
            self.close()

    # -- access ---------------------------------------------------------------------------
    def pairs(self) -> list[tuple[str, str, str]]:
        """(stage, gripper, object_id) of every indexed shard."""
        return [(e.stage, e.gripper, e.object_id) for e in self.entries]

    def grippers(self) -> list[str]:
        """The grippers of the indexed shards, sorted."""
        return sorted({e.gripper for e in self.entries})

    def __len__(self) -> int:
        return int(self._offsets[-1])

    def _locate(self, idx: int) -> tuple[int, int]:
        """(entry, row in its shard) of dataset index ``idx``."""
        if idx < 0:
            idx += len(self)
        if not 0 <= idx < len(self):
            raise IndexError(f"index {idx} out of range for {len(self)} grasps")
        e = int(np.searchsorted(self._offsets, idx, side="right") - 1)
        return e, int(self.entries[e].rows[idx - self._offsets[e]])

    def _object_info(self, entry: ShardEntry) -> dict[str, Any]:
        if not self.object_info:
            return {}
        return {"object_mesh": entry.object_mesh, "object_scale": entry.object_scale,
                "object_mass": entry.object_mass}

    def __getitem__(self, idx):  # type: ignore[override]
        if isinstance(idx, slice):
            return [self[i] for i in range(*idx.indices(len(self)))]
        e, row = self._locate(int(idx))
        entry = self.entries[e]
        f = self._file(e)
        item: dict[str, Any] = {"gripper": entry.gripper, "object_id": entry.object_id,
                                "stage": entry.stage, "row": row, **self._object_info(entry)}
        for name in self.fields:
            ds = f["grasps"][name]
            item[name] = ds.asstr()[row] if ds.dtype.kind == "O" else ds[row]
        return item

    def _entries_of(self, gripper: str | None) -> list[tuple[int, ShardEntry]]:
        chosen = [(i, e) for i, e in enumerate(self.entries) if gripper is None or e.gripper == gripper]
        if gripper is not None and not chosen:
            raise ShardError(f"no shard of gripper {gripper!r} in this dataset; "
                             f"allowed: {', '.join(self.grippers())}")
        return chosen

    def arrays(self, gripper: str | None = None, fields: Sequence[str] | None = None,
               pad: bool = False) -> dict[str, np.ndarray]:
        """Every selected row as arrays, concatenated over shards, with ``gripper``,
        ``object_id``, ``stage``, ``row`` (and the object's info) per row.

        A field whose width differs between grippers (``joints`` of a Franka and a Shadow
        hand) is refused unless ``gripper`` picks one or ``pad=True`` zero-pads it to the
        widest, with a boolean ``<field>_mask``."""
        entries = self._entries_of(gripper)
        names = list(fields) if fields is not None else list(self.fields)
        owners = [e.gripper for _, e in entries]
        ragged = [n for n in names if len({e.shapes.get(n) for _, e in entries}) > 1]
        if ragged and not pad:
            widths = "; ".join(f"{n}: " + ", ".join(sorted({f"{e.gripper} {e.shapes.get(n)}"
                                                              for _, e in entries}))
                               for n in ragged)
            raise ShardError(f"fields {', '.join(ragged)} differ in shape between grippers "
                             f"({widths}); take one gripper at a time (gripper=NAME, or batches "
                             "by gripper) or pass pad=True for zero-padded arrays with a "
                             "<field>_mask")
        out: dict[str, np.ndarray] = {}
        for name in names:
            parts = []
            for i, e in entries:
                ds = self._file(i)["grasps"][name]
                data = np.array(ds.asstr()[:], dtype=object) if ds.dtype.kind == "O" else ds[:]
                parts.append(data[e.rows])
            out.update(_stack(name, parts, pad, owners))
        meta: dict[str, list[np.ndarray]] = {k: [] for k in (*META, *OBJECT_INFO)}
        for _, e in entries:
            n = len(e.rows)
            meta["gripper"].append(np.full(n, e.gripper, dtype=object))
            meta["object_id"].append(np.full(n, e.object_id, dtype=object))
            meta["stage"].append(np.full(n, e.stage, dtype=object))
            meta["row"].append(e.rows)
            meta["object_mesh"].append(np.full(n, e.object_mesh, dtype=object))
            meta["object_scale"].append(np.full(n, e.object_scale))
            meta["object_mass"].append(np.full(n, e.object_mass))
        keep = META + (OBJECT_INFO if self.object_info else ())
        out.update({k: np.concatenate(meta[k]) if meta[k] else np.empty(0) for k in keep})
        return out

    def joint_names(self, gripper: str) -> tuple[str, ...]:
        """Column names of ``joints`` for one gripper."""
        for e in self.entries:
            if e.gripper == gripper:
                return e.joint_names
        raise ShardError(f"no shard of gripper {gripper!r} under {self.root}")

    def batch_indices(self, batch_size: int, shuffle: bool = True, seed: int = 0,
                      drop_last: bool = False) -> list[list[int]]:
        """Dataset indices in batches of one gripper each (the last batch of a gripper may be
        smaller unless ``drop_last``); with ``shuffle`` the rows and the order of the batches
        are shuffled. Pass it as a PyTorch ``DataLoader``'s ``batch_sampler``, with
        :func:`collate` as ``collate_fn``."""
        if batch_size < 1:
            raise ShardError(f"batch_size {batch_size} must be at least 1")
        rng = np.random.default_rng(seed)
        batches: list[list[int]] = []
        for g in self.grippers():
            idx = np.concatenate([np.arange(self._offsets[i], self._offsets[i + 1])
                                  for i, e in enumerate(self.entries) if e.gripper == g])
            if shuffle:
                idx = rng.permutation(idx)
            for s in range(0, len(idx), batch_size):
                sel = idx[s : s + batch_size]
                if len(sel) == batch_size or not drop_last:
                    batches.append([int(i) for i in sel])
        if shuffle:
            batches = [batches[i] for i in rng.permutation(len(batches))]
        return batches

    def batches(self, batch_size: int, shuffle: bool = True, seed: int = 0,
                gripper: str | None = None, fields: Sequence[str] | None = None,
                pad: bool = False, drop_last: bool = False) -> Iterator[dict[str, np.ndarray]]:
        """Mini-batches of arrays. Each batch holds one gripper's grasps (``gripper`` picks
        one; with ``shuffle`` the batches of all grippers come in random order), unless
        ``pad=True``: then rows of every gripper are mixed, fields of differing width padded
        with a ``<field>_mask``. The last batch (of each gripper) may be smaller unless
        ``drop_last``."""
        if batch_size < 1:
            raise ShardError(f"batch_size {batch_size} must be at least 1")
        rng = np.random.default_rng(seed)
        groups = [None] if pad else ([gripper] if gripper is not None else self.grippers())
        plan: list[tuple[dict[str, np.ndarray], np.ndarray]] = []
        for g in groups:
            data = self.arrays(gripper=gripper if pad else g, fields=fields, pad=pad)
            n = len(data["row"])
            order = rng.permutation(n) if shuffle else np.arange(n)
            for s in range(0, n, batch_size):
                if s + batch_size <= n or not drop_last:
                    plan.append((data, order[s : s + batch_size]))
        if shuffle:
            plan = [plan[i] for i in rng.permutation(len(plan))]
        for data, sel in plan:
            yield {k: v[sel] for k, v in data.items()}


def _scalar(group, name: str, default: Any) -> Any:
    if name not in group:
        return default
    value = group[name][()]
    return value.decode() if isinstance(value, bytes) else value


def _object_mesh(object_id: str, recorded: str) -> str:
    """The recorded mesh file if it is there, else the built-in set's file of that id (a run
    made on another machine or install), else the recorded path as it is."""
    if recorded and Path(recorded).is_file():
        return recorded
    return _builtin_meshes().get(object_id, recorded)


@functools.lru_cache(maxsize=1)
def _builtin_meshes() -> dict[str, str]:
    """Object id -> mesh file of the built-in set ({} without built-in data)."""
    import json

    from mgg import paths
    from mgg.errors import MggError

    try:
        folder = paths.builtin_objects_dir()
        index = json.loads((folder / "index.json").read_text())
    except (MggError, OSError, ValueError):
        return {}
    return {o["id"]: str(folder / o["file"]) for o in index.get("objects", [])
            if (folder / o.get("file", "")).is_file()}
