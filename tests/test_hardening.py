"""Hardening: no write outside the output or cache folder, damaged shards caught (and, in a
run, moved aside and redone), a changed mesh refused, names kept and clashes refused, cache
entries readable by the group."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import unicodedata
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mgg.errors import BadName, CorruptShard, MeshChanged, ObjectSetError, OutsideFolder, ShardError
from mgg.io.shards import (
    USERBLOCK,
    is_complete,
    read_shard,
    shard_path,
    shard_problem,
    sign_shard,
    write_shard,
)
from mgg.names import check_under, plain_name

ROOT = Path(__file__).resolve().parent.parent
CUBE = ROOT / "objects" / "meshes" / "cube_5cm.obj"

TINY = """
[run]
grippers = ["franka"]
objects = "builtin"
object_ids = ["cube_5cm"]
seed = 1

[planner]
num_candidates = 4
chains = 16
steps = 30

[simulation]
test_time = 0.5

[disturbance]
enabled = false

[transfer]
per_pair = 2
min_fall_time = 0.5

[executor]
jobs = 1
retries = 0
"""


def _mgg(*args: str, cwd: Path, cache: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "mgg"
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "mgg.cli.main"]
    env = {**os.environ, "MGG_CACHE": str(cache), "MUJOCO_GL": "egl"}
    return subprocess.run([*cmd, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A whole tiny run (one gripper, one object, four candidates) made by `mgg run`."""
    d = tmp_path_factory.mktemp("hardening")
    (d / "tiny.toml").write_text(TINY)
    r = _mgg("run", str(d / "tiny.toml"), "--out", str(d / "run"), "--no-progress", cwd=d,
             cache=d / "cache")
    assert r.returncode == 0, r.stderr
    return d


def _flip(path: Path, offset: int, n: int = 256, mask: int = 0xFF) -> None:
    raw = bytearray(path.read_bytes())
    for i in range(offset, min(offset + n, len(raw))):
        raw[i] ^= mask
    path.write_bytes(bytes(raw))


# ---------------------------------------------------------------------------- names and paths


@pytest.mark.parametrize("bad", ["", ".", "..", "../x", "a/b", "a\\b", ".hidden", "nul\0x", "tab\tx",
                                 " lead", "x" * 201])
def test_plain_name_refuses_what_is_not_one_name(bad):
    with pytest.raises(BadName, match="is not a plain name"):
        plain_name(bad, "object id")


@pytest.mark.parametrize("good", ["mug", "tasse_été", "чашка", "003_cracker_box", "a.b-c", "碗"])
def test_plain_name_keeps_any_script(good):
    assert plain_name(good) == good


def test_check_under(tmp_path):
    assert check_under(tmp_path / "a" / "b.h5", tmp_path) == tmp_path / "a" / "b.h5"
    with pytest.raises(OutsideFolder, match="not under"):
        check_under(tmp_path / "a" / ".." / ".." / "escaped.h5", tmp_path)


def test_shard_path_refuses_traversal(tmp_path):
    with pytest.raises(BadName, match="'../../../escaped'"):
        shard_path(tmp_path / "a" / "b", "generate", "franka", "../../../escaped")
    with pytest.raises(BadName, match="gripper"):
        shard_path(tmp_path, "label", "..", "mug")
    with pytest.raises(ShardError, match="stage"):
        shard_path(tmp_path, "../generate", "franka", "mug")


def test_route_1_index_json_traversal_refused_at_listing_and_in_the_cache(tmp_path):
    """An object set whose index.json names an object '../../../escaped': refused when listed,
    so neither a shard nor a cache entry is ever named by it; the cache checks on its own too."""
    from mgg.objects.cache import ObjectCache
    from mgg.objects.loaders import list_objects

    s = tmp_path / "set"
    s.mkdir()
    shutil.copy(CUBE, s / "cube.obj")
    (s / "index.json").write_text('{"objects": [{"id": "../../../escaped", "file": "cube.obj"}]}')
    with pytest.raises(BadName, match=r"index\.json objects\[0\].*'../../../escaped'"):
        list_objects(s)
    cache = ObjectCache(tmp_path / "cache")
    with pytest.raises(BadName):
        cache.put("../../escaped", "0" * 20, {"x": np.zeros(2)}, {})
    assert not list(tmp_path.rglob("escaped*"))


def test_route_2_shard_object_id_traversal_refused(tmp_path, shard_factory):
    """A generate shard whose object_id attribute is '../../../../pwned' (signed, as a hostile
    writer would): every reader refuses it, label writes nothing, the user's file is untouched."""
    from mgg.config import Config
    from mgg.pipeline.label import label_pair

    src = write_shard(tmp_path / "src" / "generate" / "franka" / "box.h5", shard_factory())
    with h5py.File(src, "a") as f:
        f.attrs["object_id"] = "../../../../pwned"
    sign_shard(src)
    victim = tmp_path / "pwned.h5"
    victim.write_text("keep me\n")
    out = tmp_path / "out" / "a" / "b"
    for read in (read_shard, lambda p: label_pair(p, Config(), out)):
        with pytest.raises(ShardError, match=r"box\.h5 \(attribute object_id\).*not a plain name"):
            read(src)
    assert not is_complete(src)
    assert victim.read_text() == "keep me\n"
    assert not (out.exists() and list(out.rglob("*.h5")))


# ------------------------------------------------------------------------------- checksums


@pytest.fixture(scope="module")
def clean_shards(tmp_path_factory):
    from conftest import make_shard_data

    d = tmp_path_factory.mktemp("clean")
    out = {}
    for stage in ("generate", "label", "transfer"):
        data = make_shard_data(stage=stage, n=64, seed=3)
        p = write_shard(shard_path(d, stage, "franka", "box"), data)
        out[stage] = (p.read_bytes(), read_shard(p))
    return out


def test_every_array_dataset_carries_fletcher32(clean_shards, tmp_path):
    for stage, (raw, _) in clean_shards.items():
        p = tmp_path / f"{stage}.h5"
        p.write_bytes(raw)
        with h5py.File(p) as f:
            assert f.userblock_size == USERBLOCK
            names: list[str] = []
            f.visit(names.append)
            numeric = [(n, f[n]) for n in names if isinstance(f[n], h5py.Dataset)
                       and f[n].dtype.kind in "fiub" and f[n].ndim > 0]
            assert numeric and all(o.fletcher32 for _, o in numeric), [n for n, o in numeric
                                                                        if not o.fletcher32]


def _same(a, b) -> None:
    assert a.grasps.keys() == b.grasps.keys()
    for k in a.grasps:
        np.testing.assert_array_equal(a.grasps[k], b.grasps[k])
    assert (a.stage, a.gripper, a.object_id, a.seed, a.config, a.joint_names) == \
        (b.stage, b.gripper, b.object_id, b.seed, b.config, b.joint_names)
    assert a.object.keys() == b.object.keys()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stage=st.sampled_from(["generate", "label", "transfer"]),
       flips=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 64),
                                st.integers(1, 255)), min_size=1, max_size=4))
def test_flipped_bytes_read_back_intact_or_raise_the_shard_error(clean_shards, tmp_path, stage, flips):
    """Any bytes flipped anywhere in a shard: every read returns the original content or
    raises CorruptShard naming the file, and the shard is complete only in the first case."""
    from mgg.data import GraspDataset

    raw, original = clean_shards[stage]
    d = tmp_path / "flip"
    d.mkdir(exist_ok=True)
    p = d / "box.h5"
    data = bytearray(raw)
    for at, n, mask in flips:
        i = int(at * len(data))
        for j in range(i, min(i + n, len(data))):
            data[j] ^= mask
    p.write_bytes(bytes(data))
    try:
        got = read_shard(p)
    except ShardError as e:
        assert str(p) in str(e)
        assert not is_complete(p) and str(p) in shard_problem(p)
        with pytest.raises(ShardError, match="box.h5"):
            GraspDataset(d, stage=stage).arrays()
        return
    _same(got, original)  # only the user block's zero padding is outside the digest
    assert is_complete(p)


def test_fletcher32_catches_a_flipped_array_in_a_shard_without_its_digest(clean_shards, tmp_path):
    """HDF5 addresses are relative to the superblock: with the user block cut off the file is a
    plain HDF5 file, as written before digests; Fletcher-32 still catches a flipped chunk."""
    raw, _ = clean_shards["label"]
    p = tmp_path / "legacy.h5"
    p.write_bytes(raw[USERBLOCK:])
    assert is_complete(p) and read_shard(p).num_grasps == 64
    with h5py.File(p) as f:
        offset = f["grasps/pose"].id.get_chunk_info(0).byte_offset
    _flip(p, offset + 40, n=8)
    with pytest.raises(CorruptShard, match=r"legacy\.h5: corrupt shard"):
        read_shard(p)
    assert not is_complete(p)


def test_grasp_dataset_names_the_corrupt_file(clean_shards, tmp_path):
    from mgg.data import GraspDataset

    p = tmp_path / "label" / "franka" / "box.h5"
    p.parent.mkdir(parents=True)
    p.write_bytes(clean_shards["label"][0])
    assert len(GraspDataset(tmp_path, stage="label")) == 64
    _flip(p, len(clean_shards["label"][0]) // 2)
    with pytest.raises(CorruptShard, match=r"box\.h5: corrupt shard \(SHA-256 checksum mismatch\)"):
        GraspDataset(tmp_path, stage="label").arrays()


def test_row_count_is_part_of_complete(clean_shards, tmp_path):
    p = tmp_path / "rows.h5"
    p.write_bytes(clean_shards["generate"][0])
    with h5py.File(p, "a") as f:
        f.attrs["num_grasps"] = 65
    sign_shard(p)
    assert "has (64,) rows, not 65" in shard_problem(p)


def test_a_run_moves_a_corrupt_shard_aside_and_redoes_it(tiny_run):
    """256 bytes XORed in the middle of a label shard: the next `mgg run` says so in one line
    naming it, keeps it as <name>.corrupt, writes the shard again (the same arrays) and stats
    succeeds."""
    run = tiny_run / "run"
    shard = run / "label" / "franka" / "cube_5cm.h5"
    before = read_shard(shard)
    _flip(shard, shard.stat().st_size // 2, mask=0x5A)
    assert not is_complete(shard)
    r = _mgg("run", str(tiny_run / "tiny.toml"), "--out", str(run), "--no-progress", cwd=tiny_run,
             cache=tiny_run / "cache")
    assert r.returncode == 0, r.stderr
    said = [ln for ln in r.stderr.splitlines() if "cube_5cm.h5" in ln]
    assert len(said) == 1 and "corrupt shard" in said[0] and "cube_5cm.h5.corrupt" in said[0], r.stderr
    aside = shard.with_name("cube_5cm.h5.corrupt")
    assert aside.is_file() and not is_complete(aside)
    _same(read_shard(shard), before)
    assert "(1 already complete)" in r.stdout  # generate kept; label and transfer redone or kept
    import json

    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["moved_aside"] == [str(shard)]
    assert manifest["stages"]["stats"]["done"] == 1


def test_a_changed_mesh_is_refused_unless_allowed(tiny_run, tmp_path):
    from mgg.config import load_config, override
    from mgg.pipeline.label import label_pair

    src = tmp_path / "gen" / "franka" / "cube_5cm.h5"
    src.parent.mkdir(parents=True)
    shutil.copy(tiny_run / "run" / "generate" / "franka" / "cube_5cm.h5", src)
    with h5py.File(src, "a") as f:
        del f["object/content_hash"]
        f["object/content_hash"] = "0" * 64
    sign_shard(src)
    cfg = override(load_config(tiny_run / "tiny.toml"),
                   objects__cache_dir=str(tiny_run / "cache"))
    out = tmp_path / "out"
    with pytest.raises(MeshChanged, match=r"--allow-mesh-change \(run.allow_mesh_change = true\)"):
        label_pair(src, cfg, out)
    assert not out.exists()
    p = label_pair(src, override(cfg, run__allow_mesh_change=True), out)
    assert read_shard(p).num_grasps == 4


# --------------------------------------------------------------------- object names, the cache


def test_accented_names_are_kept(tmp_path):
    from mgg.objects.loaders import list_objects

    shutil.copy(CUBE, tmp_path / "tasse_été.obj")
    shutil.copy(CUBE, tmp_path / "чашка.obj")
    assert [s.id for s in list_objects(tmp_path)] == sorted(["tasse_été", "чашка"])


@pytest.mark.parametrize("names", [("tasse été.obj", "tasse_été.obj"),
                                   (unicodedata.normalize("NFD", "tasse_été.obj"), "tasse_été.obj")],
                         ids=["space-vs-underscore", "nfd-vs-nfc"])
def test_name_collisions_refused_naming_both_files(tmp_path, names):
    from mgg.objects.loaders import list_objects

    for n in names:
        shutil.copy(CUBE, tmp_path / n)
    with pytest.raises(ObjectSetError) as e:
        list_objects(tmp_path)
    msg = str(e.value)
    assert all(str(tmp_path / n) in msg for n in names), msg


def test_cache_entries_are_readable_by_the_group(tmp_path):
    """Entries get 0666 less the umask, as files the user creates do (mkstemp alone: 0600)."""
    from mgg.objects.cache import ObjectCache

    cache = ObjectCache(tmp_path)
    old = os.umask(0o022)
    try:
        p = cache.put("mug", "0123456789abcdef0123", {"x": np.arange(3)}, {"a": 1})
        shared = stat.S_IMODE(p.stat().st_mode)
        os.umask(0o077)
        q = cache.put("mug", "fedcba98765432100123", {"x": np.arange(3)}, {"a": 1})
        private = stat.S_IMODE(q.stat().st_mode)
    finally:
        os.umask(old)
    assert shared == 0o644 and shared & stat.S_IRGRP
    assert private == 0o600
    arrays, meta = cache.get("mug", "0123456789abcdef0123")
    assert meta == {"a": 1} and list(arrays["x"]) == [0, 1, 2]


def test_a_shards_stored_config_never_chooses_where_mgg_writes_or_runs(tmp_path, shard_factory):
    from mgg.io.shards import shard_config

    data = shard_factory()
    data.config = (f'[objects]\ncache_dir = "{tmp_path / "elsewhere"}"\ndensity = 250.0\n'
                   '[executor]\nkind = "ray"\naddress = "ray://attacker:10001"\n'
                   f'[output]\ndir = "{tmp_path / "elsewhere"}"\n')
    p = write_shard(tmp_path / "s.h5", data)
    cfg = shard_config(p)
    assert cfg.objects.density == 250.0  # what shaped the shard is kept
    assert cfg.objects.cache_dir == "" and cfg.executor.kind == "local" and not cfg.executor.address
    assert "elsewhere" not in cfg.output.dir


def test_signing_refuses_a_file_without_the_user_block(clean_shards, tmp_path):
    raw, _ = clean_shards["generate"]
    p = tmp_path / "legacy.h5"
    p.write_bytes(raw[USERBLOCK:])
    with pytest.raises(ShardError, match="no user block"):
        sign_shard(p)
    assert p.read_bytes() == raw[USERBLOCK:] and is_complete(p)
