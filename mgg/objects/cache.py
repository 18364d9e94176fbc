"""The on-disk cache of prepared objects.

One entry per (mesh content, preparation parameters): ``<cache_dir>/objects/<id>-<key>.npz``
holds the arrays and a JSON ``meta`` string. ``key`` is a hash of the mesh file's bytes and
every parameter that changes the result, so editing a mesh or a setting never returns a stale
entry. Entries are written to a temporary file and renamed, so a crash leaves no half entry
and concurrent workers may race harmlessly. An entry gets the permissions of a file the user
creates (``0666`` less the umask: usually readable by the group and others), so a cache shared
by the users of a cluster is read by all of them; ids are plain names (:mod:`mgg.names`) and
every entry path lies inside the cache folder.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from mgg.names import check_under, plain_name

log = logging.getLogger(__name__)


def file_hash(path: str | os.PathLike) -> str:
    """sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def params_key(**params: Any) -> str:
    """A short stable hash of keyword parameters (JSON with sorted keys)."""
    text = json.dumps(params, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _umask() -> int:
    """The process's umask (read without changing it where /proc tells it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


class ObjectCache:
    """Get and put prepared-object entries under ``root/objects``."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root) / "objects"

    def path(self, object_id: str, key: str) -> Path:
        name = f"{plain_name(object_id, 'object id')}-{plain_name(key, 'cache key')}.npz"
        return check_under(self.root / name, self.root)

    def get(self, object_id: str, key: str) -> tuple[dict[str, np.ndarray], dict] | None:
        """(arrays, meta) of an entry, or None if absent or unreadable (it is then rebuilt)."""
        p = self.path(object_id, key)
        if not p.is_file():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            meta = json.loads(str(arrays.pop("meta")))
            return arrays, meta
        except Exception as e:  # a truncated or foreign file: rebuild it
            log.warning("cache entry %s unreadable (%s), rebuilding", p, e)
            return None

    def put(self, object_id: str, key: str, arrays: dict[str, np.ndarray], meta: dict) -> Path:
        self.root.mkdir(parents=True, exist_ok=True)
        p = self.path(object_id, key)
        fd, tmp = tempfile.mkstemp(prefix=p.stem, suffix=".tmp.npz", dir=self.root)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600: private to this user
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return p
