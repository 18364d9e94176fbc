"""What the shard checksums cost: CPU seconds to write, read and check a label shard, with the
checksums (SHA-256 in the user block, Fletcher-32 per dataset) against the same shard without
them, measured in the same run.

The baseline is the shard as written before checksums: the same arrays, no Fletcher-32, no
user block (``write_shard(..., checksums=False)`` does not exist on purpose, so the baseline
is built here with plain h5py from the shard's own datasets, same compression and chunking
rule).

    python scripts/bench_shards.py [--grasps 8000] [--repeat 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from mgg.io.shards import (
    USERBLOCK,
    is_complete,
    read_shard,
    shard_path,
    sign_shard,
    verify_checksum,
    write_shard,
)


def label_data(n: int):
    """A schema-complete label shard of ``n`` grasps of a 7-joint gripper (random content)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from conftest import make_shard_data

    data = make_shard_data(stage="label", n=n, seed=0)
    j = 7
    rng = np.random.default_rng(0)
    data.joint_names = [f"j{i}" for i in range(j)]
    data.joint_units = ["rad"] * j
    for k in ("joints", "contact_joints"):
        data.grasps[k] = rng.uniform(-1, 1, size=(n, j))
    data.grasps["contact_distance"] = rng.uniform(0, 0.01, size=(n, 12))
    data.config = "[run]\nseed = 0\n" * 40
    return data


def plain_copy(src: Path, dst: Path) -> None:
    """The shard as before checksums: no user block, no Fletcher-32, same data and compression."""
    with h5py.File(src) as f, h5py.File(dst, "w") as g:
        for k, v in f.attrs.items():
            g.attrs[k] = v

        def copy(name, obj):
            if isinstance(obj, h5py.Group):
                g.require_group(name)
                return
            kw = {}
            if obj.ndim and obj.dtype.kind != "O":
                kw = {"compression": obj.compression, "chunks": obj.chunks} if obj.compression else {}
            ds = g.create_dataset(name, data=obj[()], dtype=obj.dtype, **kw)
            for k, v in obj.attrs.items():
                ds.attrs[k] = v

        f.visititems(copy)


def names_only(path: Path) -> bool:
    """The completeness check before checksums: it opens and names every required field."""
    from mgg.io import schema

    with h5py.File(path) as f:
        return all(r.name in f["grasps"] for r in schema.required("label"))


def cpu(fn, repeat: int) -> float:
    t0 = time.process_time()
    for _ in range(repeat):
        fn()
    return (time.process_time() - t0) / repeat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=8000)
    ap.add_argument("--repeat", type=int, default=20)
    a = ap.parse_args()
    data = label_data(a.grasps)
    with tempfile.TemporaryDirectory() as d:
        out = shard_path(d, "label", "franka", "mug")
        write = cpu(lambda: write_shard(out, data), a.repeat)
        sign = cpu(lambda: sign_shard(out), a.repeat)
        plain = Path(d) / "plain.h5"
        plain_copy(out, plain)
        with h5py.File(plain) as f:
            assert f.userblock_size == 0 and not f["grasps/pose"].fletcher32
        rows = [
            ("write_shard (checksums)", write, None),
            ("of which SHA-256 signing", sign, None),
            ("read_shard, checksums", cpu(lambda: read_shard(out), a.repeat), "read"),
            ("read_shard, no checksums", cpu(lambda: read_shard(plain), a.repeat), "read0"),
            ("is_complete, checksums", cpu(lambda: is_complete(out), a.repeat), "done"),
            ("is_complete, no checksums (reads all)", cpu(lambda: is_complete(plain), a.repeat), "done0"),
            ("field names only (the old check)", cpu(lambda: names_only(plain), a.repeat), "names"),
            ("of which SHA-256 verify", cpu(lambda: verify_checksum(out), a.repeat), None),
        ]
        size, size0 = out.stat().st_size, plain.stat().st_size
    t = {k: v for _, v, k in rows if k}
    print(f"label shard, {a.grasps} grasps: {size / 1e6:.2f} MB with checksums "
          f"(user block {USERBLOCK} B), {size0 / 1e6:.2f} MB without")
    for name, v, _ in rows:
        print(f"  {name:40s} {v * 1e3:8.2f} ms CPU")
    print(f"  read_shard with / without checksums:   {t['read'] / t['read0']:.2f}x")
    print(f"  is_complete with / without checksums:  {t['done'] / t['done0']:.2f}x")
    print(f"  is_complete / the old field-name check: {t['done'] / t['names']:.2f}x")


if __name__ == "__main__":
    main()
