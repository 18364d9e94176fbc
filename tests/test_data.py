import multiprocessing as mp
from pathlib import Path

import numpy as np
import pytest

from mgg.data import GraspDataset, collate
from mgg.errors import ShardError
from mgg.io.shards import read_shard, shard_path, write_shard


@pytest.fixture
def run_dir(tmp_path, shard_factory):
    for i, (g, o) in enumerate([("franka", "box"), ("franka", "mug"), ("fetch", "box")]):
        write_shard(shard_path(tmp_path, "label", g, o), shard_factory("label", g, o, n=10, seed=i))
    write_shard(shard_path(tmp_path, "generate", "franka", "box"),
                shard_factory("generate", "franka", "box", n=7, seed=9))
    return tmp_path


def test_index_and_filters(run_dir):
    with pytest.raises(ShardError, match="several stages"):
        GraspDataset(run_dir)  # a generate and a label shard of a pair: never mixed unasked
    ds = GraspDataset(run_dir, stage="all")
    assert len(ds) == 37 and len(ds.pairs()) == 4
    assert GraspDataset(run_dir, grippers=["fetch"]).stage == "label"  # one stage: taken
    lab = GraspDataset(run_dir, stage="label")
    assert len(lab) == 30
    fr = GraspDataset(run_dir, stage="label", grippers=["franka"])
    assert {p[1] for p in fr.pairs()} == {"franka"} and len(fr) == 20
    held = GraspDataset(run_dir, stage="label", min_fall_time=3.0)
    arr = held.arrays(fields=["fall_time", "pose"])
    assert len(arr["fall_time"]) == len(held) and np.all(arr["fall_time"] >= 3.0)
    box = GraspDataset(run_dir, stage="label", objects=["mug"])
    assert box.pairs() == [("label", "franka", "mug")]


def test_items_match_shard_rows(run_dir, shard_factory):
    ds = GraspDataset(run_dir, stage="label", grippers=["fetch"])
    ref = shard_factory("label", "fetch", "box", n=10, seed=2)
    for i in range(len(ds)):
        item = ds[i]
        np.testing.assert_array_equal(item["pose"], ref.grasps["pose"][item["row"]])
        assert item["status"] == ref.grasps["status"][item["row"]]
    assert ds.joint_names("fetch") == ("finger_joint1", "finger_joint2")
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_batches_cover_every_row_once(run_dir):
    ds = GraspDataset(run_dir, stage="label", grippers=["franka"])
    seen = []
    for b in ds.batches(8, shuffle=True, seed=1, gripper="franka"):
        assert b["joints"].shape[1] == 2
        seen.extend(zip(b["object_id"], b["row"], strict=True))
    assert len(seen) == len(set(seen)) == len(ds)


def _worker_read(args):
    ds, idx = args
    return [ds[i]["pose"].tolist() for i in idx]


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_two_worker_processes(run_dir, method):
    ds = GraspDataset(run_dir, stage="label")
    expected = [ds[i]["pose"].tolist() for i in range(len(ds))]  # parent has open handles now
    ctx = mp.get_context(method)
    chunks = [list(range(0, len(ds), 2)), list(range(1, len(ds), 2))]
    with ctx.Pool(2) as pool:
        parts = pool.map(_worker_read, [(ds, c) for c in chunks])
    got = {}
    for c, p in zip(chunks, parts, strict=True):
        got.update(dict(zip(c, p, strict=True)))
    assert [got[i] for i in range(len(ds))] == expected


def test_bad_folder_and_stage(tmp_path):
    with pytest.raises(ShardError, match="no such folder"):
        GraspDataset(tmp_path / "nope")
    with pytest.raises(ShardError, match="unknown stage"):
        GraspDataset(tmp_path, stage="labels")


# ------------------------------------------------- a real run of a two- and a five-finger hand

TWO_HANDS = {"run": {"grippers": ["franka", "shadow"], "objects": "builtin",
                     "object_ids": ["cube_5cm"]},
             "planner": {"num_candidates": 6, "chains": 64},
             "transfer": {"per_pair": 3, "min_fall_time": 0.0}, "executor": {"jobs": 1}}


@pytest.fixture(scope="module")
def two_hands(tmp_path_factory):
    """generate, label and transfer of the Franka (2 joints) and the Shadow hand (24) on the
    cube, a few candidates each: the pipeline's own shards, through the public API."""
    import mgg
    from mgg.config import config_from_dict

    out = tmp_path_factory.mktemp("two_hands")
    result = mgg.run(config_from_dict(TWO_HANDS), out, jobs=1)
    assert result.failed == 0
    return out


def test_several_grippers_refused_unpadded_then_padded(two_hands):
    ds = GraspDataset(two_hands, stage="label")
    assert ds.grippers() == ["franka", "shadow"]
    with pytest.raises(ShardError, match="contact_distance, .*joints.* differ in shape between grippers"):
        ds.arrays()
    with pytest.raises(ShardError, match="pad=True"):
        ds.arrays(fields=["contact_distance"])
    arr = ds.arrays(pad=True)
    n = len(ds)
    assert arr["joints"].shape == (n, 24) and arr["joints_mask"].shape == (n, 24)
    franka = arr["gripper"] == "franka"
    assert arr["joints_mask"][franka].sum(axis=1).tolist() == [2] * int(franka.sum())
    assert arr["joints_mask"][~franka].all()
    assert np.all(arr["joints"][franka][:, 2:] == 0)
    # padding keeps the values: the Shadow's rows are its shard's
    sh = ds.arrays(gripper="shadow")
    np.testing.assert_array_equal(arr["joints"][~franka], sh["joints"])
    assert arr["contact_distance"].shape[1] == sh["contact_distance"].shape[1] > \
        ds.arrays(gripper="franka")["contact_distance"].shape[1]
    assert "pose_mask" not in arr  # equal widths need no mask


def test_batches_by_gripper_cover_every_row_once(two_hands):
    ds = GraspDataset(two_hands, stage="label")
    seen, widths = [], {}
    for b in ds.batches(4, shuffle=True, seed=3):
        (g,) = set(b["gripper"])  # one gripper per batch
        widths.setdefault(g, set()).add(b["joints"].shape[1])
        assert b["joints"].shape[1] == len(ds.joint_names(g))
        seen.extend(zip(b["gripper"], b["row"], strict=True))
    assert widths == {"franka": {2}, "shadow": {24}}
    assert len(seen) == len(set(seen)) == len(ds)
    padded = list(ds.batches(5, pad=True, seed=1))
    assert sum(len(b["row"]) for b in padded) == len(ds)
    assert all(b["joints"].shape[1] == 24 and "joints_mask" in b for b in padded)


def test_items_carry_the_object(two_hands):
    ds = GraspDataset(two_hands, stage="transfer")
    item = ds[0]
    assert item["stage"] == "transfer" and item["object_id"] == "cube_5cm"
    assert item["object_mesh"].endswith("cube_5cm.obj") and Path(item["object_mesh"]).is_file()
    assert item["object_scale"] == 1.0
    shard = read_shard(two_hands / "transfer" / item["gripper"] / "cube_5cm.h5")
    assert item["object_mass"] == pytest.approx(float(shard.object["mass"])) and item["object_mass"] > 0
    arr = ds.arrays(gripper="shadow", fields=["fall_time"])
    assert set(arr["object_mesh"]) == {item["object_mesh"]}
    bare = GraspDataset(two_hands, stage="transfer", object_info=False)
    assert "object_mesh" not in bare[0] and "object_mass" not in bare.arrays(gripper="franka")


def test_stages_kept_apart_unless_asked(two_hands):
    with pytest.raises(ShardError, match="several stages"):
        GraspDataset(two_hands)
    every = GraspDataset(two_hands, stage="all")
    assert {s for s, _, _ in every.pairs()} == {"generate", "label", "transfer"}
    assert "fall_time" not in every.fields  # only the fields every stage has
    assert len(every) == sum(len(GraspDataset(two_hands, stage=s)) for s in
                             ("generate", "label", "transfer"))


def _load_batch(args):
    """What a DataLoader worker does with a batch sampler: fetch the items, collate them."""
    ds, indices, pad = args
    return collate([ds[i] for i in indices], pad=pad)


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_worker_processes_by_gripper_and_padded(two_hands, method):
    ds = GraspDataset(two_hands, stage="label")
    sampler = ds.batch_indices(3, shuffle=True, seed=0)
    assert sorted(i for b in sampler for i in b) == list(range(len(ds)))
    ctx = mp.get_context(method)
    with ctx.Pool(2) as pool:
        batches = pool.map(_load_batch, [(ds, b, False) for b in sampler])
        mixed = pool.map(_load_batch, [(ds, list(range(len(ds))), True)])[0]
    for idx, b in zip(sampler, batches, strict=True):
        (g,) = set(b["gripper"])
        assert b["joints"].shape == (len(idx), len(ds.joint_names(g)))
        for k, i in enumerate(idx):
            np.testing.assert_array_equal(b["joints"][k], ds[i]["joints"])
            assert b["object_mesh"][k] == ds[i]["object_mesh"]
    np.testing.assert_array_equal(mixed["joints"], ds.arrays(pad=True)["joints"])
    with pytest.raises(ShardError, match="differs in shape"):
        collate([ds[i] for i in range(len(ds))])
