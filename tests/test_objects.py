"""The object library: the built-in set, loaders, preparation, distance field, body, CLI."""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from mgg.config import ObjectsConfig
from mgg.errors import MeshError, UnknownObject
from mgg.objects.cache import ObjectCache
from mgg.objects.loaders import BUILTIN_DIR, ObjectSource, find_object, list_objects, load_mesh
from mgg.objects.prepare import prepare_object, prepare_set, repair_mesh
from mgg.objects.sdf import VoxelSDF

ROOT = Path(__file__).resolve().parent.parent


def fast_cfg(tmp_path, **kw) -> ObjectsConfig:
    """Cheap preparation: a coarse distance field; CoACD only where a test needs it."""
    base = {"cache_dir": str(tmp_path / "cache"), "sdf_resolution": 20, "sdf_max_spacing": 0.02}
    base.update(kw)
    return ObjectsConfig(**base)


def write_mesh(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path


# --- the built-in set ---------------------------------------------------------------------


def test_builtin_set_is_complete_and_small():
    doc = json.loads((BUILTIN_DIR / "index.json").read_text())
    objs = doc["objects"]
    assert len(objs) >= 24
    ids = [o["id"] for o in objs]
    assert len(set(ids)) == len(ids)
    cats = {o["category"] for o in objs}
    for need in ("box", "cylinder", "sphere", "capsule", "cone", "ellipsoid", "mug", "bowl", "cup",
                 "bottle", "torus", "bracket", "handle", "banana", "glass", "tray"):
        assert need in cats, need
    assert sum(not o["convex"] for o in objs) >= 10
    for o in objs:
        assert {"id", "name", "category", "file", "made"} <= set(o)
        assert 0.03 - 1e-6 <= max(o["extents_m"]) <= 0.25 + 1e-6, o["id"]
    size = sum(p.stat().st_size for p in BUILTIN_DIR.rglob("*") if p.is_file())
    assert size < 3e6
    sources = list_objects("builtin")
    assert [s.id for s in sources] == sorted(ids)
    assert all(s.path.is_file() and s.set_name == "builtin" for s in sources)


def test_builtin_meshes_are_clean_solids():
    for s in list_objects():
        mesh, repairs = repair_mesh(load_mesh(s))
        assert mesh.is_watertight and mesh.volume > 0, s.id
        assert not [r for r in repairs if "merged" not in r], (s.id, repairs)


def test_make_objects_is_reproducible(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "scripts" / "make_objects.py"), "--out", str(tmp_path)],
                   check=True, capture_output=True)
    assert filecmp.cmp(tmp_path / "index.json", BUILTIN_DIR / "index.json", shallow=False)
    for p in (BUILTIN_DIR / "meshes").iterdir():
        assert filecmp.cmp(tmp_path / "meshes" / p.name, p, shallow=False), p.name


def test_every_builtin_object_prepares(tmp_path):
    # cheap settings (CoACD stops at the first level); the default settings run in the slow test
    cfg = fast_cfg(tmp_path, coacd_threshold=1.0, coacd_max_parts=2)
    done, failed = prepare_set(list_objects(), cfg)
    assert failed == []
    assert len(done) >= 24
    for o in done:
        assert o.mass > 0 and o.mass_source == "mesh", o.id
        assert np.all(np.linalg.eigvalsh(o.inertia) > 0), o.id
        assert o.parts and all(len(p.vertices) >= 4 for p in o.parts)
        rec = o.record()
        assert rec["id"] == o.id and rec["num_parts"] == len(o.parts) and len(rec["content_hash"]) == 64


@pytest.mark.slow
def test_every_builtin_object_prepares_default_settings(tmp_path):
    done, failed = prepare_set(list_objects(), ObjectsConfig(cache_dir=str(tmp_path)))
    assert failed == []
    by_id = {o.id: o for o in done}
    assert len(by_id["mug"].parts) >= 3 and len(by_id["bowl"].parts) >= 3
    assert all(len(o.parts) == 1 for o in done if o.category in ("box", "sphere", "cylinder"))


# --- mass, decomposition, body ------------------------------------------------------------


def test_ten_cm_cube_weighs_a_tenth_of_a_kilo(tmp_path):
    o = prepare_object(find_object("cube_10cm"), fast_cfg(tmp_path))
    assert o.density == 100.0 and o.friction == 0.5
    assert o.mass == pytest.approx(0.1, rel=1e-9)
    assert o.volume == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_allclose(o.com, 0.0, atol=1e-12)
    np.testing.assert_allclose(o.inertia, np.eye(3) * 0.1 * (0.1**2 + 0.1**2) / 12, rtol=1e-9, atol=1e-15)
    assert len(o.parts) == 1 and o.decomposition["method"] == "convex_hull"
    o2 = prepare_object(find_object("cube_10cm"), fast_cfg(tmp_path, density=250.0))
    assert o2.mass == pytest.approx(0.25)


def test_record_round_trips_through_a_shard(tmp_path):
    import dataclasses

    from conftest import make_shard_data

    from mgg.io.shards import read_shard, write_shard

    o = prepare_object(find_object("cube_5cm"), fast_cfg(tmp_path))
    rec = o.record()
    data = dataclasses.replace(make_shard_data(object_id=o.id), object=rec)
    back = read_shard(write_shard(tmp_path / "s.h5", data)).object
    assert back["id"] == "cube_5cm" and back["content_hash"] == o.source_hash
    assert back["mass"] == pytest.approx(o.mass) and back["num_parts"] == 1
    np.testing.assert_allclose(back["inertia"], o.inertia)
    assert back["decomposition"] == rec["decomposition"]
    assert list(back["repairs"]) == rec["repairs"]


def _inside_hull(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    eq = ConvexHull(vertices).equations
    return (points @ eq[:, :3].T + eq[:, 3] <= 1e-9).all(axis=1)


@pytest.fixture(scope="module")
def mug(tmp_path_factory):
    """The built-in mug (1.1k faces) through CoACD (a lighter search than the default, for time)."""
    cache = tmp_path_factory.mktemp("mugcache")
    cfg = fast_cfg(cache, sdf_resolution=48, sdf_max_spacing=0.0025, coacd_mcts_iterations=20)
    return prepare_object(find_object("mug"), cfg)


def test_mug_decomposes_and_its_handle_hole_is_free(mug):
    o = mug
    assert o.decomposition["method"] == "coacd" and o.decomposition["seed"] == 0
    assert len(o.parts) >= 3
    # the handle's hole: the handle (a half torus, R 2.8 cm, r 0.65 cm) reaches to +x; the hole's
    # middle is 2.37 cm in from that end, at mid-height (make_objects centres the mesh on its box)
    hole = np.array([[o.mesh.bounds[1, 0] - 0.0237, 0.0, 0.0]])
    assert _inside_hull(hole, np.asarray(o.mesh.vertices))  # a single hull would fill it
    for p in o.parts:
        assert not _inside_hull(hole, p.vertices)[0]
    d, n = o.sdf.query(hole)
    assert d[0] > 0.005
    # the parts cover the solid: points inside the mesh are inside some part
    inner = trimesh.sample.volume_mesh(o.mesh, 300)
    covered = np.zeros(len(inner), bool)
    for p in o.parts:
        covered |= _inside_hull(inner, p.vertices)
    assert covered.mean() > 0.97
    assert o.mass == pytest.approx(100.0 * o.mesh.volume)


def test_object_body_in_mujoco(mug):
    import mujoco

    o = mug
    from mgg.objects.body import add_object_body

    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1], pos=[0, 0, -0.1])
    body = add_object_body(spec, o, name="obj", friction=0.7)
    assert body.name == "obj"
    model = spec.compile()
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "obj")
    assert model.body_mass[bid] == pytest.approx(o.mass)
    np.testing.assert_allclose(model.body_ipos[bid], o.com, atol=1e-9)
    np.testing.assert_allclose(np.sort(model.body_inertia[bid]), np.sort(np.linalg.eigvalsh(o.inertia)),
                               rtol=1e-6)
    groups = model.geom_group[model.geom_bodyid == bid]
    assert (groups == 3).sum() == len(o.parts) and (groups == 2).sum() == 1
    coll = (model.geom_bodyid == bid) & (model.geom_group == 3)
    np.testing.assert_allclose(model.geom_friction[coll, 0], 0.7)
    assert np.all(model.geom_contype[(model.geom_bodyid == bid) & (model.geom_group == 2)] == 0)
    data = mujoco.MjData(model)
    for _ in range(300):
        mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all() and data.qpos[2] < 0.0  # fell onto the plane, stays finite
    assert not any(w.number for w in data.warning)


def test_decomposition_is_seeded_capped_and_simplifies_big_meshes():
    from mgg.objects.decompose import cluster_simplify, decompose

    cross = trimesh.load(BUILTIN_DIR / "meshes" / "cross.obj", force="mesh")
    a = decompose(cross, threshold=0.05, max_parts=32, seed=3)
    b = decompose(cross, threshold=0.05, max_parts=32, seed=3)
    assert len(a.parts) >= 2 and len(a.parts) == len(b.parts)
    for pa, pb in zip(a.parts, b.parts, strict=True):
        np.testing.assert_array_equal(pa.vertices, pb.vertices)
    capped = decompose(cross, threshold=0.05, max_parts=2, seed=3)
    assert len(capped.parts) <= 2 and capped.params["max_parts"] == 2
    big = trimesh.creation.icosphere(subdivisions=5, radius=0.05)  # 20k faces
    v, f = cluster_simplify(big.vertices, big.faces, 2000)
    assert len(f) <= 2000 and len(f) > 200
    assert trimesh.Trimesh(v, f).bounds == pytest.approx(big.bounds, abs=2e-3)


# --- the distance field -------------------------------------------------------------------


@pytest.mark.parametrize("object_id", ["can", "torus_ring", "cup"])
def test_sdf_agrees_with_trimesh(object_id):
    mesh = trimesh.load(BUILTIN_DIR / "meshes" / f"{object_id}.obj", force="mesh")
    sdf = VoxelSDF.build(mesh, 64, 0.0025)
    rng = np.random.default_rng(0)
    surf, _ = trimesh.sample.sample_surface(mesh, 1000, seed=1)
    near = surf + rng.normal(0, 0.002, surf.shape)
    ref = -trimesh.proximity.signed_distance(mesh, near)  # trimesh: positive inside
    d, n = sdf.query(near)
    err = np.abs(d - ref)
    assert np.percentile(err, 99) < 1.0e-3 and err.max() < 1.5e-3
    assert np.all(np.sign(d[np.abs(ref) > 1.5e-3]) == np.sign(ref[np.abs(ref) > 1.5e-3]))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    cp, _, _ = trimesh.proximity.closest_point(mesh, near)
    away = ref > 1e-3  # outside (inside a wall thinner than two voxels the normal can flip)
    true_n = (near - cp)[away] * np.sign(ref[away])[:, None]
    true_n /= np.linalg.norm(true_n, axis=1, keepdims=True)
    assert np.percentile(np.einsum("ij,ij->i", n[away], true_n), 5) > 0.9
    # far: inside the grid and beyond it
    lo, hi = mesh.bounds
    far = rng.uniform(lo - 0.06, hi + 0.06, (400, 3))
    ref_far = -trimesh.proximity.signed_distance(mesh, far)
    d_far, _ = sdf.query(far, normals=False)
    inside_box = np.all((far >= sdf.bounds[0]) & (far <= sdf.bounds[1]), axis=1)
    assert np.abs(d_far - ref_far)[inside_box].max() < 2e-3
    out = ~inside_box
    assert np.all(d_far[out] >= ref_far[out] - 1e-3)  # an upper bound beyond the grid
    assert np.all(np.abs(d_far[out] - ref_far[out]) < 0.25 * ref_far[out] + 2e-3)


def test_sdf_query_shapes_and_distance_only():
    mesh = trimesh.creation.box(extents=[0.05, 0.04, 0.03])
    sdf = VoxelSDF.build(mesh, 32)
    p = np.array([[0.01, 0.0, 0.012], [0.1, 0.0, 0.0], [0.0, 0.0, 0.025]])
    d, n = sdf.query(p)
    assert d.shape == (3,) and n.shape == (3, 3)
    np.testing.assert_allclose(d, [-0.003, 0.075, 0.01], atol=2e-4)
    np.testing.assert_allclose(n, [[0, 0, 1], [1, 0, 0], [0, 0, 1]], atol=1e-3)
    d2, none = sdf.query(p, normals=False)
    assert none is None
    np.testing.assert_allclose(d2, d, atol=1e-12)
    rt = VoxelSDF.from_arrays(sdf.to_arrays())
    np.testing.assert_array_equal(rt.query(p)[0], d)
    np.testing.assert_allclose(rt.query(p)[1], n, atol=2e-3)


# --- loaders ------------------------------------------------------------------------------


def _box(*ext):
    return trimesh.creation.box(extents=ext)


def test_google_scanned_objects_layout(tmp_path):
    root = tmp_path / "gso"
    for name, ext in (("Mug_Red", (0.08, 0.08, 0.1)), ("Toy_Block", (0.05, 0.05, 0.05))):
        d = root / name
        write_mesh(d / "meshes" / "model.obj", _box(*ext))
        (d / "meshes" / "model.mtl").write_text("newmtl material_0\n")
        (d / "materials" / "textures").mkdir(parents=True)
        (d / "model.config").write_text("<model/>")
        (d / "model.sdf").write_text("<sdf/>")
        (d / "thumbnails").mkdir()
    (root / "not_a_model").mkdir()  # skipped with a warning
    sources = list_objects(root)
    assert [s.id for s in sources] == ["Mug_Red", "Toy_Block"]
    assert all(s.category == "gso" and s.path.name == "model.obj" for s in sources)
    assert list_objects(root, fmt="gso") == sources
    o = prepare_object(sources[1], fast_cfg(tmp_path))
    assert o.mass == pytest.approx(100 * 0.05**3)


def test_ycb_layout_with_ply_fallback(tmp_path):
    root = tmp_path / "ycb"
    write_mesh(root / "002_master_chef_can" / "google_16k" / "textured.obj",
               trimesh.creation.cylinder(radius=0.05, height=0.14, sections=32))
    write_mesh(root / "002_master_chef_can" / "google_16k" / "nontextured.ply",
               trimesh.creation.cylinder(radius=0.05, height=0.14, sections=32))
    write_mesh(root / "003_cracker_box" / "google_16k" / "nontextured.ply", _box(0.16, 0.06, 0.21))
    (root / "004_sugar_box" / "poisson").mkdir(parents=True)  # no google_16k: skipped
    sources = list_objects(root)
    assert [s.id for s in sources] == ["002_master_chef_can", "003_cracker_box"]
    assert sources[0].path.name == "textured.obj" and sources[1].path.name == "nontextured.ply"
    assert sources[1].name == "cracker box"
    o = prepare_object(sources[1], fast_cfg(tmp_path))
    assert o.mass == pytest.approx(100 * 0.16 * 0.06 * 0.21)


def test_plain_folder_formats_and_stable_ids(tmp_path):
    root = tmp_path / "meshes"
    for suffix in ("obj", "stl", "ply", "off", "glb"):
        write_mesh(root / f"box_{suffix}.{suffix}", _box(0.05, 0.04, 0.03))
    write_mesh(root / "same.obj", _box(0.05, 0.05, 0.05))
    write_mesh(root / "same.stl", _box(0.05, 0.05, 0.05))
    write_mesh(root / "sub" / "thing.stl", _box(0.05, 0.05, 0.05))
    ids = [s.id for s in list_objects(root)]
    assert len(set(ids)) == len(ids) == 8
    assert {"same_obj", "same_stl", "sub_thing", "box_glb"} <= set(ids)
    assert ids == [s.id for s in list_objects(root)]
    for s in list_objects(root):
        assert load_mesh(s).extents.max() == pytest.approx(0.05)
    with pytest.raises(UnknownObject, match="did you mean 'same_obj'"):
        find_object("same_ob", root)
    with pytest.raises(UnknownObject, match="not found"):
        list_objects(tmp_path / "nope")


def test_bad_files_are_reported_by_name_and_skipped(tmp_path):
    root = tmp_path / "set"
    root.mkdir()
    write_mesh(root / "good.stl", _box(0.05, 0.05, 0.05))
    (root / "empty.obj").write_text("")
    (root / "garbage.obj").write_bytes(b"\x00\x01 this is not a mesh \xff" * 20)
    (root / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    (root / "flat.obj").write_text("v 0 0 0\nv 0.05 0 0\nv 0.05 0.05 0\nv 0 0.05 0\nf 1 2 3\nf 1 3 4\n")
    write_mesh(root / "millimetres.stl", _box(50.0, 40.0, 30.0))
    done, failed = prepare_set(list_objects(root), fast_cfg(tmp_path))
    assert [o.id for o in done] == ["good"]
    errs = dict(failed)
    assert set(errs) == {"empty", "garbage", "nan", "flat", "millimetres"}
    assert "empty" in errs["empty"]
    assert "'garbage'" in errs["garbage"] and ("not a readable mesh" in errs["garbage"]
                                               or "no triangles" in errs["garbage"])
    assert "NaN" in errs["nan"]
    assert "zero volume" in errs["flat"]
    assert "scale" in errs["millimetres"] and "0.001" in errs["millimetres"]
    with pytest.raises(MeshError, match="'empty'"):
        prepare_object(find_object("empty", root), fast_cfg(tmp_path))
    # the scale option makes the millimetre mesh usable
    o = prepare_object(find_object("millimetres", root, scale=0.001), fast_cfg(tmp_path))
    assert o.extents.max() == pytest.approx(0.05) and o.scale == 0.001


def test_repair_is_recorded(tmp_path):
    box = _box(0.05, 0.05, 0.05)
    tri = box.vertices[box.faces]  # a triangle soup: every vertex duplicated
    faces = np.arange(len(tri) * 3).reshape(-1, 3)
    faces[0] = faces[0][::-1]  # one face wound the wrong way
    verts = tri.reshape(-1, 3)
    verts = np.vstack([verts, verts[:3]])
    faces = np.vstack([faces, [[len(verts) - 3, len(verts) - 2, len(verts) - 2]]])  # degenerate
    soup = trimesh.Trimesh(verts, faces, process=False)
    root = tmp_path / "soup"
    write_mesh(root / "soup.ply", soup)
    o = prepare_object(list_objects(root)[0], fast_cfg(tmp_path))
    text = "; ".join(o.repairs)
    assert "merged" in text and "degenerate" in text and "winding" in text
    assert o.mesh.is_watertight and o.mass == pytest.approx(100 * 0.05**3)
    assert o.record()["repairs"] == o.repairs


def test_open_mesh_falls_back_to_convex_parts(tmp_path, caplog):
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=24)
    top = cyl.face_normals[:, 2] > 0.9
    open_cup = trimesh.Trimesh(cyl.vertices, cyl.faces[~top], process=False)  # no lid: 24-gon hole
    root = tmp_path / "open"
    write_mesh(root / "open_can.stl", open_cup)
    with caplog.at_level("WARNING"):
        o = prepare_object(list_objects(root)[0], fast_cfg(tmp_path, coacd_threshold=1.0, coacd_max_parts=2))
    assert o.mass_source == "convex_parts"
    assert any("not watertight" in r for r in o.repairs)
    assert "not watertight" in caplog.text
    assert o.mass == pytest.approx(100 * cyl.volume, rel=0.05)
    assert o.record()["mass_source"] == "convex_parts"


# --- cache --------------------------------------------------------------------------------


def test_cached_preparation_is_reused(tmp_path, monkeypatch):
    root = tmp_path / "set"
    write_mesh(root / "block.stl", _box(0.06, 0.04, 0.02))
    cfg = fast_cfg(tmp_path)
    src = list_objects(root)[0]
    first = prepare_object(src, cfg)
    entries = sorted(p.name for p in ObjectCache(cfg.cache_dir).root.iterdir())
    assert len(entries) == 2  # the object and its convex parts

    import mgg.objects.prepare as prep

    def boom(*a, **k):
        raise AssertionError("recomputed despite the cache")

    monkeypatch.setattr(prep, "decompose", boom)
    monkeypatch.setattr(prep.VoxelSDF, "build", boom)
    again = prepare_object(src, cfg)
    assert again.cache_key == first.cache_key and again.mass == first.mass
    np.testing.assert_array_equal(again.sdf.table[:, 0], first.sdf.table[:, 0])
    np.testing.assert_allclose(again.sdf.table[:, 1:], first.sdf.table[:, 1:], atol=2e-3)
    np.testing.assert_array_equal(again.mesh.faces, first.mesh.faces)
    assert again.record()["decomposition"] == first.record()["decomposition"]
    # a new density reuses the cached parts but not the object entry; so the SDF is rebuilt
    with pytest.raises(AssertionError, match="recomputed"):
        prepare_object(src, ObjectsConfig(**{**cfg.__dict__, "density": 500.0}))
    monkeypatch.undo()
    # changed content: a new key
    write_mesh(root / "block.stl", _box(0.06, 0.04, 0.03))
    changed = prepare_object(src, cfg)
    assert changed.cache_key != first.cache_key and changed.source_hash != first.source_hash
    assert changed.mass == pytest.approx(100 * 0.06 * 0.04 * 0.03)


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    from mgg.paths import cache_dir as default_cache_dir

    monkeypatch.setenv("MGG_CACHE", str(tmp_path / "env"))
    assert default_cache_dir("") == tmp_path / "env"
    assert default_cache_dir(str(tmp_path / "cfg")) == tmp_path / "cfg"
    monkeypatch.delenv("MGG_CACHE")
    assert default_cache_dir("") == Path.home() / ".cache" / "mgg"


# --- CLI ----------------------------------------------------------------------------------


def test_cli_list_prepare_show(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from mgg.cli.main import cli

    monkeypatch.setenv("MGG_CACHE", str(tmp_path / "cache"))
    runner = CliRunner()
    r = runner.invoke(cli, ["objects", "list"])
    assert r.exit_code == 0, r.output
    assert "mug" in r.output and "wine_glass" in r.output
    root = tmp_path / "set"
    write_mesh(root / "block.stl", _box(0.06, 0.04, 0.02))
    (root / "broken.obj").write_text("")
    r = runner.invoke(cli, ["objects", "list", str(root)])
    assert r.exit_code == 0 and "block" in r.output and "2 objects" in r.output
    r = runner.invoke(cli, ["objects", "prepare", str(root)])
    assert r.exit_code == 1
    assert "block" in r.output and "FAILED object 'broken'" in r.output and "1 prepared, 1 failed" in r.output
    r = runner.invoke(cli, ["objects", "prepare", str(root), "--ids", "block"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(cli, ["objects", "prepare", str(root), "--ids", "blok"])
    assert r.exit_code == 2 and "did you mean 'block'" in r.output
    png = tmp_path / "block.png"
    r = runner.invoke(cli, ["objects", "show", "block", "--set", str(root), "--out", str(png),
                            "--size", "320x160"])
    if r.exit_code != 0 and "offscreen renderer" in r.output:
        pytest.skip("no offscreen GL on this machine")
    assert r.exit_code == 0, r.output
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 500
    from mgg.report.png import read_png

    # the mesh (left) and its convex parts (right) seen from the same view: the same silhouette
    img = read_png(png)
    lit = img.max(axis=2) > 20  # the object on a black background
    left, right = lit[:, :160], lit[:, 160:]
    assert left.sum() > 500
    assert (left & right).sum() / (left | right).sum() > 0.9


def test_object_source_is_plain_data():
    s = ObjectSource("a", "a", Path("/x.obj"))
    assert s.scale == 1.0 and s.category == "" and s.set_name == ""


# --- several sources, portable records, fast preparation ----------------------------------


def _gso_and_ycb(tmp_path: Path) -> tuple[Path, Path]:
    """A Google Scanned Objects folder and a YCB folder, in their own layouts."""
    gso, ycb = tmp_path / "data" / "gso", tmp_path / "data" / "ycb"
    for name, ext in (("Can_Thing", (0.06, 0.06, 0.1)), ("Toy_Block", (0.05, 0.05, 0.05))):
        write_mesh(gso / name / "meshes" / "model.obj", _box(*ext))
    write_mesh(ycb / "003_cracker_box" / "google_16k" / "textured.obj", _box(0.16, 0.06, 0.21))
    write_mesh(ycb / "010_potted_meat_can" / "google_16k" / "nontextured.ply", _box(0.1, 0.05, 0.08))
    return gso, ycb


def test_several_sources_keep_their_sets_ids(tmp_path):
    from mgg.config import config_from_dict

    gso, ycb = _gso_and_ycb(tmp_path)
    cfg = config_from_dict({"run": {"objects": [{"path": str(gso), "format": "gso"},
                                                {"path": str(ycb), "format": "ycb", "scale": 0.5}]}})
    sources = list_objects(cfg.run.objects)
    assert [s.id for s in sources] == ["003_cracker_box", "010_potted_meat_can", "Can_Thing", "Toy_Block"]
    by_id = {s.id: s for s in sources}
    assert by_id["Can_Thing"].relpath == "Can_Thing/meshes/model.obj" and by_id["Can_Thing"].scale == 1.0
    assert by_id["003_cracker_box"].relpath == "003_cracker_box/google_16k/textured.obj"
    assert by_id["003_cracker_box"].scale == 0.5 and by_id["003_cracker_box"].set_name == "ycb"
    assert find_object("Toy_Block", cfg.run.objects).path == gso / "Toy_Block" / "meshes" / "model.obj"
    # the list survives the config's TOML round trip
    from mgg.config import tomllib

    again = config_from_dict(tomllib.loads(cfg.to_toml()))
    assert again.run.objects == cfg.run.objects


def test_an_id_in_two_sources_is_refused_naming_both(tmp_path):
    from mgg.errors import ObjectSetError

    gso, _ = _gso_and_ycb(tmp_path)
    other = tmp_path / "other"
    write_mesh(other / "Toy_Block" / "meshes" / "model.obj", _box(0.04, 0.04, 0.04))
    with pytest.raises(ObjectSetError, match=r"'Toy_Block' is in two sources: .*gso/Toy_Block.*other/Toy_Block"):
        list_objects([{"path": str(gso), "format": "gso"}, {"path": str(other), "format": "gso"}])


def test_bad_source_lists_are_refused(tmp_path):
    from mgg.config import config_from_dict
    from mgg.errors import ConfigError

    with pytest.raises(ConfigError, match=r"run.objects\[0\].format = 'obj' is not allowed"):
        config_from_dict({"run": {"objects": [{"path": "x", "format": "obj"}]}})
    with pytest.raises(ConfigError, match=r"run.objects\[1\].where"):
        config_from_dict({"run": {"objects": [{"path": "x"}, {"path": "y", "where": 1}]}})
    with pytest.raises(ConfigError, match=r"run.objects\[0\].scale"):
        config_from_dict({"run": {"objects": [{"path": "x", "scale": -1}]}})


def test_shard_record_is_portable_and_found_on_another_machine(tmp_path, monkeypatch):
    """The record names set, path inside the set and hash; a copy of the set elsewhere (another
    machine) is found through the configured set."""
    import os
    import shutil

    from mgg.objects.prepare import recorded_object

    gso, _ = _gso_and_ycb(tmp_path)
    src = find_object("Toy_Block", [{"path": str(gso), "format": "gso"}])
    rec = prepare_object(src, fast_cfg(tmp_path)).record()
    assert rec["source_file"] == "Toy_Block/meshes/model.obj" and rec["set_name"] == "gso"
    assert not any(str(tmp_path) in str(v) for v in rec.values())
    moved = tmp_path / "elsewhere" / "gso"
    shutil.copytree(gso, moved)
    shutil.rmtree(gso)
    obj = recorded_object(rec, fast_cfg(tmp_path / "b"), [{"path": str(moved), "format": "gso"}])
    assert obj.source_hash == rec["content_hash"] and Path(obj.source_path).is_relative_to(moved)
    with pytest.raises(UnknownObject, match=r"names it 'gso/Toy_Block/meshes/model.obj'.*MGG_OBJECT_SETS"):
        recorded_object(rec, fast_cfg(tmp_path / "b"), "builtin")
    # or the machine lists where its sets are
    monkeypatch.setenv("MGG_OBJECT_SETS", str(tmp_path / "nowhere") + os.pathsep + str(moved.parent))
    assert recorded_object(rec, fast_cfg(tmp_path / "b"), "builtin").source_hash == rec["content_hash"]


def test_version_2_record_with_an_absolute_path_is_still_read(tmp_path):
    from mgg.objects.prepare import recorded_object

    mesh = write_mesh(tmp_path / "m" / "box.stl", _box(0.05, 0.05, 0.05))
    rec = {"id": "box", "source_file": str(mesh), "scale": 1.0}
    assert recorded_object(rec, fast_cfg(tmp_path), "builtin").source_path == str(mesh)


def _scan_like(kind: str, faces: int = 20000, sigma: float = 0.0001, seed: int = 0) -> trimesh.Trimesh:
    """A closed mesh of ``faces`` or more triangles with smooth normal noise of ``sigma`` [m]."""
    rng = np.random.default_rng(seed)
    if kind == "can":
        m = trimesh.creation.cylinder(radius=0.034, height=0.1, sections=64)
    else:  # a cup: 4 mm wall
        prof = np.array([[0.0, 0.0], [0.04, 0.0], [0.04, 0.09], [0.036, 0.09], [0.036, 0.006], [0.0, 0.006]])
        m = trimesh.creation.revolve(prof, sections=64)
    while len(m.faces) < faces:
        m = m.subdivide()
    m = trimesh.Trimesh(m.vertices, m.faces, process=True)
    return trimesh.Trimesh(m.vertices + m.vertex_normals * rng.normal(0, sigma, (len(m.vertices), 1)),
                           m.faces, process=False)


def test_near_convex_scan_is_one_hull_without_coacd(tmp_path, monkeypatch):
    import mgg.objects.decompose as dec

    def no_coacd(*a, **k):
        raise AssertionError("CoACD must not run on a nearly convex mesh")

    monkeypatch.setattr(dec, "_run_coacd", no_coacd)
    monkeypatch.setattr(dec, "_coacd_within", no_coacd)
    path = write_mesh(tmp_path / "can.stl", _scan_like("can"))
    obj = prepare_object(ObjectSource("can", "can", path), fast_cfg(tmp_path))
    assert len(obj.parts) == 1 and obj.decomposition["method"] == "convex_hull"
    assert 0.95 <= obj.decomposition["volume_ratio"] < 0.995  # a scan: not exactly convex
    hull = trimesh.Trimesh(obj.parts[0].vertices, obj.parts[0].faces)
    assert abs(hull.volume - obj.volume) / obj.volume < 0.05


def test_parts_keep_at_most_max_hull_vertices(tmp_path):
    """A scan's hull keeps its noise's vertices; the part keeps the ones that shape it most (an
    inner hull holding 99 % of the full one's volume: 128 would hold less on this can, so it
    keeps 256), and 0 keeps them all."""
    from mgg.config import config_from_dict
    from mgg.errors import ConfigError
    from mgg.objects.decompose import convex_hull_part

    path = write_mesh(tmp_path / "can.stl", _scan_like("can"))
    full = prepare_object(ObjectSource("can", "can", path), fast_cfg(tmp_path, max_hull_vertices=0))
    capped = prepare_object(ObjectSource("can", "can", path), fast_cfg(tmp_path, max_hull_vertices=128))
    assert len(full.parts[0].vertices) > 300 and len(capped.parts[0].vertices) == 256
    assert capped.decomposition["max_hull_vertices"] == 128
    vol = [trimesh.Trimesh(o.parts[0].vertices, o.parts[0].faces).volume for o in (full, capped)]
    assert 0.99 <= vol[1] / vol[0] <= 1.0 + 1e-9  # inside the full hull, and close to it
    assert np.all(trimesh.Trimesh(full.parts[0].vertices, full.parts[0].faces).contains(
        capped.parts[0].vertices * 0.999))
    box = convex_hull_part(trimesh.creation.box().vertices, 64)  # fewer than the cap: unchanged
    assert len(box.vertices) == 8
    with pytest.raises(ConfigError, match="max_hull_vertices = 4 is too few"):
        config_from_dict({"objects": {"max_hull_vertices": 4}})


def test_coacd_over_its_time_budget_warns_and_falls_back(caplog):
    """A CPU budget CoACD cannot meet: a warning, the hull, and the fallback recorded; within
    its budget, the parts (CoACD runs in a child process either way)."""
    from mgg.objects.decompose import decompose

    mug, _ = repair_mesh(load_mesh(find_object("mug")))
    with caplog.at_level("WARNING"):
        d = decompose(mug, time_budget=0.01)
    assert d.params["fallback"] == "convex_hull (over the time budget)" and len(d.parts) == 1
    assert "over its budget of 0.01 CPU s" in caplog.text
    bracket, _ = repair_mesh(load_mesh(find_object("l_bracket")))
    ok = decompose(bracket, time_budget=30)
    assert "fallback" not in ok.params and len(ok.parts) == len(decompose(bracket).parts) > 1
    assert 0 < ok.params["cpu_seconds"] < 30


def test_run_plans_two_sources_and_an_id_file(tmp_path):
    from click.testing import CliRunner

    from mgg.cli.main import cli
    from mgg.config import config_from_dict
    from mgg.pipeline.plan import plan_run

    gso, ycb = _gso_and_ycb(tmp_path)
    ids = tmp_path / "ids.txt"
    ids.write_text("# the paper's subset\nToy_Block\n003_cracker_box  # a box\n\n")
    cfg = config_from_dict({"run": {"grippers": ["franka"], "object_ids_file": str(ids),
                                    "objects": [{"path": str(gso), "format": "gso"},
                                                {"path": str(ycb), "format": "ycb"}]}})
    plan = plan_run(cfg)
    assert plan.object_ids == ("003_cracker_box", "Toy_Block")
    assert plan.pairs == (("franka", "003_cracker_box"), ("franka", "Toy_Block"))
    # mgg run --objects: ids of the config's set are checked before anything runs
    r = CliRunner().invoke(cli, ["run", "quick", "--objects", "mgu", "--out", str(tmp_path / "run")])
    assert r.exit_code == 2 and "'mgu'" in r.output and "mug" in r.output
    assert not (tmp_path / "run").exists()
    # two sets on the command line: a misspelt id of the list is answered with their ids
    bad = tmp_path / "bad.txt"
    bad.write_text("Toy_Blok\n")
    r = CliRunner().invoke(cli, ["run", "quick", "--objects", str(gso), "--objects", str(ycb),
                                 "--object-ids-file", str(bad), "--out", str(tmp_path / "run")])
    assert r.exit_code == 2 and "'Toy_Blok'" in r.output and "Toy_Block" in r.output, r.output
    assert not (tmp_path / "run").exists()


def test_a_folder_of_sets_and_of_links_to_them(tmp_path):
    """A folder holding a GSO and a YCB folder (or links to them) lists each set with its own
    ids, not as plain meshes named by their paths."""
    gso, ycb = _gso_and_ycb(tmp_path)
    want = ["003_cracker_box", "010_potted_meat_can", "Can_Thing", "Toy_Block"]
    assert [s.id for s in list_objects(tmp_path / "data")] == want
    links = tmp_path / "links"
    links.mkdir()
    (links / "gso").symlink_to(gso, target_is_directory=True)
    (links / "ycb").symlink_to(ycb, target_is_directory=True)
    listed = list_objects(links)
    assert [s.id for s in listed] == want
    assert {s.set_name for s in listed} == {"gso", "ycb"}
