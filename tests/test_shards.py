import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from mgg.errors import ShardError
from mgg.io import schema
from mgg.io.shards import is_complete, read_shard, shard_path, sign_shard, write_shard


@pytest.mark.parametrize("stage", schema.STAGES)
def test_round_trip(tmp_path, shard_factory, stage):
    data = shard_factory(stage=stage)
    p = write_shard(shard_path(tmp_path, stage, "franka", "box_5cm"), data)
    assert p == tmp_path / stage / "franka" / "box_5cm.h5"
    back = read_shard(p)
    assert (back.stage, back.gripper, back.object_id, back.seed) == (stage, "franka", "box_5cm", 0)
    assert back.joint_names == data.joint_names and back.joint_units == data.joint_units
    assert back.config == data.config and back.schema_version == schema.SCHEMA_VERSION
    assert set(back.grasps) == set(data.grasps)
    for k, v in data.grasps.items():
        if np.asarray(v).dtype.kind == "O":
            assert list(back.grasps[k]) == list(v)
        else:
            np.testing.assert_array_equal(back.grasps[k], v)
    for f in schema.REQUIRED[stage]:
        assert back.units[f.name] == f.units
    assert back.object["decomposition"] == {"threshold": 0.05, "seed": 0}
    np.testing.assert_array_equal(back.object["inertia"], np.eye(3) * 1e-6)
    assert back.gripper_info["joint_names"] == ["finger_joint1", "finger_joint2"]
    assert is_complete(p)


def test_plain_h5py_reads_schema(tmp_path, shard_factory):
    """What the README tells a user to do with plain h5py works."""
    p = write_shard(tmp_path / "s.h5", shard_factory(stage="label"))
    with h5py.File(p, "r") as f:
        assert f.attrs["schema_version"] == schema.SCHEMA_VERSION and f.attrs["stage"] == "label"
        assert isinstance(f.attrs["gripper"], str)
        names = f["grasps/joint_names"].asstr()[:]
        assert list(names) == ["finger_joint1", "finger_joint2"]
        assert f["grasps/pose"].shape == (6, 7)
        assert f["grasps/fall_time"].attrs["units"] == "s"
        assert set(f["grasps/status"].asstr()[:]) <= set(schema.STATUSES)
        for name, ds in f["grasps"].items():
            assert "units" in ds.attrs, name
        for grp in ("object", "gripper"):
            for name, ds in f[grp].items():
                assert "units" in ds.attrs, (grp, name)
        assert f["object/mass"].attrs["units"] == "kg"
        assert f["object/source_file"].asstr()[()] == "objects/box.obj"
        np.testing.assert_allclose(np.linalg.norm(f["grasps/pose"][:, 3:], axis=1), 1.0)


def test_missing_field_refused_on_write_and_read(tmp_path, shard_factory):
    data = shard_factory(stage="label")
    del data.grasps["fall_time"]
    with pytest.raises(ShardError, match="fall_time"):
        write_shard(tmp_path / "x.h5", data)
    p = write_shard(tmp_path / "y.h5", shard_factory(stage="label"))
    with h5py.File(p, "a") as f:
        del f["grasps/fall_time"]
    sign_shard(p)  # a shard edited by hand, then signed: intact but incomplete
    with pytest.raises(ShardError, match=r"y\.h5.*fall_time"):
        read_shard(p)
    assert not is_complete(p)


def test_unknown_version_refused(tmp_path, shard_factory):
    p = write_shard(tmp_path / "v.h5", shard_factory())
    with h5py.File(p, "a") as f:
        f.attrs["schema_version"] = 99
    sign_shard(p)
    with pytest.raises(ShardError, match=r"v\.h5.*schema version 99"):
        read_shard(p)


def test_truncated_and_garbage_files_refused(tmp_path, shard_factory):
    p = write_shard(tmp_path / "t.h5", shard_factory(n=2000))
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ShardError, match=r"t\.h5"):
        read_shard(p)
    g = tmp_path / "g.h5"
    g.write_bytes(b"not hdf5 at all")
    with pytest.raises(ShardError, match=r"g\.h5.*not a readable HDF5"):
        read_shard(g)
    with pytest.raises(ShardError, match="no such shard"):
        read_shard(tmp_path / "missing.h5")


def test_bad_shape_refused(tmp_path, shard_factory):
    data = shard_factory()
    data.grasps["joints"] = np.zeros((6, 3))
    with pytest.raises(ShardError, match="joints"):
        write_shard(tmp_path / "b.h5", data)


def test_killed_writer_leaves_no_final_file(tmp_path):
    """SIGKILL a process that rewrites a large shard over and over: the final name is always
    either absent or a complete, readable shard; never a partial file."""
    target = tmp_path / "k" / "big.h5"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(os.path.dirname(__file__))!r})
        from conftest import make_shard_data
        from mgg.io.shards import write_shard
        i = 0
        while True:
            d = make_shard_data(n=200_000, seed=i)
            write_shard({str(target)!r}, d, compression="none")
            i += 1
    """)
    for delay in (0.3, 0.9, 1.7):
        proc = subprocess.Popen([sys.executable, "-c", script])
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if target.exists():
            read_shard(target)  # complete, or this raises
            assert is_complete(target)
        leftovers = [p.name for p in target.parent.glob("*") if p.name != target.name] \
            if target.parent.exists() else []
        assert all(n.startswith(".") and n.endswith(".tmp") for n in leftovers)
