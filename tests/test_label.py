"""The fall-off harness, the label stage, Table II and `mgg show` (physical tests can fail).

The physical tests use the Franka hand (70 N per finger: one 140 N actuator shared by two
mirrored fingers) on the built-in 5 cm cube. Where a test needs an object to fall, its
mass is chosen from the grip so that physics, not luck, decides: a centred pinch holds
while ``m g < 2 mu F`` = 70 N at mu 0.5, 1.4 N at mu 0.01.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mgg.config import Config, SimulationConfig, override
from mgg.sim.falloff import run_grasps, simulate_grasp
from mgg.sim.scene import build_scene, palm_normal_in_world

mujoco = pytest.importorskip("mujoco")

GRIP_PER_FINGER = 70.0  # [N] the Franka model's squeeze
BOX = 0.05  # [m] edge of the built-in cube_5cm
# palm frame in the object frame for a centred pinch: the box centre sits 45 mm in front of
# the palm, level with the middle of the Franka's pads (pads span 33-54 mm)
CENTRED = np.array([0.0, 0.0, -0.045, 1.0, 0.0, 0.0, 0.0])
OPEN = np.array([0.04, 0.04])


def _objects_cfg(density: float, friction: float = 0.5):
    return dataclasses.replace(Config().objects, density=density, friction=friction)


_OBJ_CACHE: dict = {}


def box(density: float = 100.0, friction: float = 0.5):
    """The built-in 5 cm cube, prepared by the object library at ``density``."""
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    key = (density, friction)
    if key not in _OBJ_CACHE:
        _OBJ_CACHE[key] = prepare_object(find_object("cube_5cm"), _objects_cfg(density, friction))
    return _OBJ_CACHE[key]


@pytest.fixture(scope="module")
def franka():
    from mgg.grippers.registry import get_gripper

    return get_gripper("franka")


def one(scene, pose=CENTRED, joints=OPEN, mode="label"):
    data = mujoco.MjData(scene.model)
    return simulate_grasp(scene, data, pose, joints, mode)


def test_centred_box_holds_3s(franka):
    obj = box(100.0)
    assert obj.mass == pytest.approx(100.0 * BOX ** 3, rel=0.02)
    r = one(build_scene(franka, obj))
    assert r.status == "held" and r.fall_time == 3.0
    assert r.slip_time == -1.0
    assert r.n_contact_links == 2
    # fingers stopped at the box faces (25 mm each), within a millimetre of soft contact
    np.testing.assert_allclose(r.contact_joints, [BOX / 2, BOX / 2], atol=1.5e-3)
    assert r.penetration == 0.0


@pytest.mark.parametrize("offset", [[0.0, 0.0, 0.10], [0.10, 0.0, 0.0]])
def test_box_10cm_away_gets_minus_one(franka, offset):
    # the object frame moves 10 cm along the palm normal (beyond the fingertips) or sideways
    pose = CENTRED.copy()
    pose[:3] -= offset
    r = one(build_scene(franka, box(100.0)), pose)
    assert r.status == "no_contact" and r.fall_time == -1.0
    assert np.all(np.isnan(r.contact_joints))


def test_low_friction_falls_within_1s(franka):
    # a steel-dense cube (8000 kg/m^3, ~1 kg, 9.8 N): held at mu 0.5 (35 N of friction), but
    # at mu 0.01 the pinch gives 1.4 N. (At the paper's 100 kg/m^3 the 12.5 g cube needs only
    # mu >= 0.0009 under 2 x 70 N, so there mu = 0.01 rightly still holds: checked too.)
    obj = box(8000.0)
    weight = obj.mass * 9.81
    assert 2 * 0.01 * GRIP_PER_FINGER < weight < 2 * 0.5 * GRIP_PER_FINGER
    assert one(build_scene(franka, obj, friction=0.5)).status == "held"
    r = one(build_scene(franka, obj, friction=0.01))
    assert r.status == "fell" and 0.0 <= r.fall_time < 1.0
    assert 0.0 <= r.slip_time <= r.fall_time
    assert one(build_scene(franka, box(100.0), friction=0.01)).status == "held"


def test_100x_denser_box_falls(franka):
    # 1000 kg/m^3 (125 g) holds; 100 times denser (12.5 kg, 123 N) exceeds the 70 N of
    # friction at mu 0.5. (100 x the paper's 100 kg/m^3 is 1.25 kg, which the Franka holds.)
    light, heavy = box(1000.0), box(100000.0)
    assert heavy.mass == pytest.approx(100 * light.mass, rel=1e-6)
    assert heavy.mass * 9.81 > 2 * 0.5 * GRIP_PER_FINGER > light.mass * 9.81
    assert one(build_scene(franka, light)).status == "held"
    r = one(build_scene(franka, heavy))
    assert r.status == "fell" and 0.0 <= r.fall_time < 1.0


def test_off_centre_pinch_floats_the_blocked_object(franka):
    # 8 mm off-centre along the squeeze axis: the first pad stops on the held cube and the
    # mirrored second pad cannot reach it. Strictly held, that is "no contact"; with
    # free_when_blocked the cube floats (weightless) into the pinch and then holds.
    pose = CENTRED.copy()
    pose[1] = 0.008
    obj = box(100.0)
    strict = build_scene(franka, obj, dataclasses.replace(SimulationConfig(), free_when_blocked=False))
    r = one(strict, pose)
    assert r.status == "partial_contact" and r.n_contact_links == 1
    r = one(build_scene(franka, obj), pose)
    assert r.status == "held" and r.n_contact_links == 2
    np.testing.assert_allclose(r.contact_joints, [BOX / 2, BOX / 2], atol=1.5e-3)


def test_palm_normal_along_gravity(franka):
    from mgg.grippers.registry import get_gripper, list_grippers

    for name in list_grippers():  # every built-in gripper
        scene = build_scene(get_gripper(name), box(100.0))
        n = palm_normal_in_world(scene)
        assert float(np.dot(n, scene.gravity_direction())) == pytest.approx(1.0, abs=1e-9), name
    # and the object really falls along the palm normal: a grasp that fails moves along it
    scene = build_scene(franka, box(8000.0), friction=0.01)
    data = mujoco.MjData(scene.model)
    simulate_grasp(scene, data, CENTRED, OPEN)
    start = scene.object_start_pose(CENTRED)[:3]
    moved = data.qpos[scene.object_qpos:scene.object_qpos + 3] - start
    assert moved[2] < 0 and abs(moved[2]) > 5 * np.linalg.norm(moved[:2])


def _batch(n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    poses = np.tile(CENTRED, (n, 1))
    poses[:, 0] += rng.uniform(-0.02, 0.02, n)
    poses[:, 2] += rng.uniform(-0.012, 0.03, n)
    ang = rng.uniform(-0.6, 0.6, n)
    poses[:, 3], poses[:, 6] = np.cos(ang / 2), np.sin(ang / 2)
    return poses, np.tile(OPEN, (n, 1))


def test_identical_inputs_identical_results(franka):
    scene = build_scene(franka, box(1000.0))
    poses, joints = _batch()
    poses[-1, 2] -= 0.10  # one beyond the fingertips
    a = run_grasps(scene, poses, joints, jobs=1)
    b = run_grasps(scene, poses, joints, jobs=2)
    c = run_grasps(build_scene(franka, box(1000.0)), poses, joints, jobs=2)
    for other in (b, c):
        for k, v in a.as_fields().items():
            np.testing.assert_array_equal(v, other.as_fields()[k], err_msg=k)
    assert len(set(a.status)) >= 2  # the batch exercises more than one outcome


def test_unstable_grasp_is_recorded_and_batch_completes(franka):
    scene = build_scene(franka, box(100.0))
    poses, joints = _batch(6)
    bad_joint = joints.copy()
    bad_joint[2, 0] = np.nan  # a corrupt candidate
    bad_pose = poses.copy()
    bad_pose[4, 3:] = 0.0  # a zero quaternion: no rotation at all
    bad_pose[5, 0] = 1e11  # the object beyond MuJoCo's largest value: its BADQPOS warning
    ref = run_grasps(scene, poses, joints, jobs=2)
    rows = np.isin(np.arange(6), [4, 5])[:, None]
    r = run_grasps(scene, np.where(rows, bad_pose, poses), bad_joint, jobs=2)
    assert r.status[[2, 4, 5]].tolist() == ["unstable"] * 3
    assert r.fall_time[2] == -1.0 and 2 in r.reasons
    assert "BADQPOS" in r.reasons[5]
    keep = [0, 1, 3]
    np.testing.assert_array_equal(r.fall_time[keep], ref.fall_time[keep])
    np.testing.assert_array_equal(r.status[keep], ref.status[keep])


def test_exploding_velocity_guard(franka):
    # with max_speed 0.2 m/s a falling object counts as exploding, a held one does not:
    # the guard acts per grasp and the batch completes
    scene = build_scene(franka, box(8000.0), friction=0.01)
    guarded = dataclasses.replace(scene, sim=dataclasses.replace(scene.sim, max_speed=0.2))
    poses = np.stack([CENTRED, CENTRED])
    held_scene = build_scene(franka, box(100.0))
    assert run_grasps(scene, poses, np.tile(OPEN, (2, 1))).status.tolist() == ["fell", "fell"]
    r = run_grasps(guarded, poses, np.tile(OPEN, (2, 1)), jobs=2)
    assert r.status.tolist() == ["unstable", "unstable"] and "velocity" in r.reasons[0]
    held = dataclasses.replace(held_scene, sim=dataclasses.replace(held_scene.sim, max_speed=0.2))
    assert run_grasps(held, poses[:1], OPEN[None]).status.tolist() == ["held"]


def test_transfer_mode_starts_open_and_hold_vs_squeeze(franka):
    obj = box(24000.0)  # 3 kg: 29 N of weight needs the squeeze (2 x 70 N x 0.5) to stay up
    scene = build_scene(franka, obj)
    # transfer ignores the given joints and starts open
    r = one(scene, CENTRED, np.array([0.0, 0.0]), mode="transfer")
    assert r.status == "held"
    np.testing.assert_allclose(r.contact_joints, [BOX / 2, BOX / 2], atol=2e-3)
    # the same, with the finger marked "hold": it keeps its contact value, no more squeeze
    held = dataclasses.replace(scene, hold_after_contact=np.ones_like(scene.hold_after_contact))
    r2 = one(held, CENTRED, None, mode="transfer")
    assert r2.status == "fell"


def _generate_shard(tmp_path, franka, n=6):
    from mgg.io.schema import REQUIRED
    from mgg.io.shards import ShardData, shard_path, write_shard

    obj = box(100.0)
    poses, joints = _batch(n)
    poses[0] = CENTRED
    poses[1, :3] = CENTRED[:3] - [0.0, 0.0, 0.10]  # 10 cm off: no contact
    grasps = {"pose": poses, "joints": joints}
    nc = len(franka.spec.virtual_contacts)
    for f in REQUIRED["generate"]:
        if f.name not in grasps:
            grasps[f.name] = np.zeros((n, nc)) if f.shape == ("C",) else np.zeros(n)
    data = ShardData(stage="generate", gripper="franka", object_id=obj.id,
                     joint_names=list(franka.joint_names), joint_units=["m", "m"], grasps=grasps,
                     object=obj.record(), gripper_info=franka.info(), seed=0,
                     config=Config().to_toml())
    return write_shard(shard_path(tmp_path, "generate", "franka", obj.id), data)


def test_label_pair_writes_a_complete_ranked_shard_and_resumes(tmp_path, franka):
    from mgg.io.schema import REQUIRED
    from mgg.io.shards import read_shard
    from mgg.pipeline.label import label_pair

    gen = _generate_shard(tmp_path, franka)
    cfg = override(Config(), executor__jobs=2)
    out = label_pair(gen, cfg, tmp_path, jobs=2)
    s = read_shard(out)
    assert s.stage == "label" and s.num_grasps == 6
    for f in REQUIRED["label"]:
        assert f.name in s.grasps, f.name
    np.testing.assert_array_equal(s.grasps["pose"], read_shard(gen).grasps["pose"])
    assert s.grasps["status"][0] == "held" and s.grasps["fall_time"][0] == 3.0
    assert s.grasps["status"][1] == "no_contact" and s.grasps["fall_time"][1] == -1.0
    rank = s.grasps["rank"]
    assert sorted(rank.tolist()) == list(range(6))
    ft = s.grasps["fall_time"]
    assert np.all(np.diff(ft[np.argsort(rank)]) <= 0)  # rank 0 = longest fall time
    assert s.attrs["physics_dt"] == cfg.simulation.timestep
    mtime = out.stat().st_mtime_ns
    assert label_pair(gen, cfg, tmp_path) == out and out.stat().st_mtime_ns == mtime


def test_cli_label_stats_show(tmp_path, franka):
    from click.testing import CliRunner

    from mgg.cli.main import cli
    from mgg.report.png import read_png

    _generate_shard(tmp_path / "run", franka)
    runner = CliRunner()
    res = runner.invoke(cli, ["label", str(tmp_path / "run"), "--out", str(tmp_path / "run"),
                              "--jobs", "2", "--no-progress"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, ["stats", str(tmp_path / "run"), "--plot"])
    assert res.exit_code == 0, res.output
    assert "franka" in res.output and ">3s %" in res.output
    md = (tmp_path / "run" / "stats" / "table2.md").read_text()
    csv = (tmp_path / "run" / "stats" / "table2.csv").read_text().splitlines()
    assert md.startswith("| gripper") and csv[1].startswith("franka,2,")
    row = dict(zip(csv[0].split(","), csv[1].split(","), strict=True))
    assert math.isclose(float(row[">0s %"]) + float(row["failure %"]), 100.0)
    assert row["grasps"] == "6"
    img = read_png(tmp_path / "run" / "stats" / "fall_time_franka.png")
    assert img.ndim == 3 and img.shape[2] == 3 and (img != 255).any()
    shard = tmp_path / "run" / "label" / "franka" / "cube_5cm.h5"
    png = tmp_path / "show.png"
    res = runner.invoke(cli, ["show", str(shard), "--rank", "0", "--out", str(png), "--size", "160"])
    if res.exit_code != 0 and "gl" in (str(res.exception) + res.output).lower():
        pytest.skip(f"no offscreen OpenGL here: {res.exception}")
    assert res.exit_code == 0, res.output
    img = read_png(png)
    assert img.shape == (160, 2 * 160 + 4, 3)
    left, right = img[:, :160], img[:, 164:]
    assert left.std() > 5 and right.std() > 5  # something was drawn
    res = runner.invoke(cli, ["show", str(shard), "--index", "99", "--out", str(png)])
    assert res.exit_code == 2 and "out of range" in res.output


@pytest.mark.parametrize("condim", [3, 4])
def test_the_pyramid_contains_the_friction_cone(condim):
    """A 1 kg box on a plane, pushed sideways with 0.9 mu m g along the contact frame's
    diagonal and then with 1.2 mu m g along its axis. Coulomb (the elliptic cone) holds the
    first and lets the second slide; MuJoCo's own pyramid (inscribed) lets the diagonal push
    slide (it bounds |f1| + |f2| by mu N there); mgg's pyramid, the coefficients x
    sqrt(condim - 1), contains the cone: it holds both."""
    from mgg.sim.scene import apply_options, pyramid_scale

    mu, mass, g = 0.5, 1.0, 9.81

    def slide(cone: str, pyramid: str, force: np.ndarray) -> float:
        cfg = SimulationConfig(cone=cone, pyramid_friction=pyramid, condim=condim)
        spec = mujoco.MjSpec()
        apply_options(spec.option, cfg)
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1],
                                friction=[0, 0, 0], condim=condim)
        body = spec.worldbody.add_body(pos=[0, 0, 0.05])
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05], mass=mass,
                      friction=np.array([mu, 0.005, 0.0001]) * pyramid_scale(cfg),
                      condim=condim, priority=1)
        m = spec.compile()
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 100)  # settle on the plane
        x0 = d.qpos[:2].copy()
        d.xfrc_applied[1, :3] = force
        mujoco.mj_step(m, d, 250)  # 0.5 s
        return float(np.linalg.norm(d.qpos[:2] - x0))

    weight = mu * mass * g
    diagonal = 0.9 * weight * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    axis = 1.2 * weight * np.array([1.0, 0.0, 0.0])
    held, slid = 2e-3, 0.02  # [m] in 0.5 s (a slide at 0.2 mu g covers over 0.1 m; a hold
    #                           near the pyramid's limit creeps under a millimetre)
    assert slide("elliptic", "circumscribed", diagonal) < held
    assert slide("elliptic", "circumscribed", axis) > slid
    assert slide("pyramidal", "inscribed", diagonal) > slid
    assert slide("pyramidal", "circumscribed", diagonal) < held
    assert slide("pyramidal", "circumscribed", axis) < held


def test_pyramid_friction_scales_the_object_in_the_scene(franka):
    from mgg.sim.scene import pyramid_scale

    obj = box(100.0)
    for cone, pyramid, condim, factor in (("elliptic", "circumscribed", 4, 1.0),
                                          ("pyramidal", "inscribed", 4, 1.0),
                                          ("pyramidal", "circumscribed", 4, math.sqrt(3.0)),
                                          ("pyramidal", "circumscribed", 3, math.sqrt(2.0))):
        sim = SimulationConfig(cone=cone, pyramid_friction=pyramid, condim=condim)
        assert pyramid_scale(sim) == pytest.approx(factor)
        m = build_scene(franka, obj, sim).model
        obj_geoms = m.geom_bodyid == m.body("object").id
        assert np.allclose(m.geom_friction[obj_geoms, 0], obj.friction * factor)


def test_config_strings_become_enums():
    from mgg.sim.scene import apply_options

    spec = mujoco.MjSpec()
    apply_options(spec.option, SimulationConfig(cone="pyramidal", integrator="RK4", solver="CG",
                                                multiccd=False, noslip_iterations=3, iterations=30))
    m = spec.compile()
    assert m.opt.iterations == 30
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG
    assert m.opt.noslip_iterations == 3
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD
    apply_options(spec.option, SimulationConfig())
    m = spec.compile()
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 10.0
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD


@pytest.mark.parametrize("inertia", [1.0, 10.0])
def test_a_floating_object_answers_forces_as_if_float_inertia_times_as_heavy(franka, inertia):
    """Weightless and away from the fingers, a force F moves the object F t^2 / (2 k m) in t
    (k = float_inertia), along F only."""
    from mgg.sim.backend import WELD_EASE
    from mgg.sim.mujoco_backend import MujocoBackend

    obj = box(1000.0)
    scene = build_scene(franka, obj, SimulationConfig(float_inertia=inertia))
    assert (scene.float_eq >= 0) == (inertia > 1)
    m = scene.model
    mass = float(m.body_mass[scene.object_body])
    start = scene.object_start_pose(np.array([0.0, 0.0, -0.5, 1.0, 0.0, 0.0, 0.0]))  # 0.5 m out
    qpos = np.array(m.qpos0)
    qpos[scene.object_qpos:scene.object_qpos + 7] = start
    be = MujocoBackend(scene, slots=1)
    be.reset(np.array([0]), qpos[None])
    k, f = 100, 1.0  # steps, newtons along world x
    force = np.zeros((1, k, 3))
    force[:, :] = -mass * np.asarray(m.opt.gravity) + np.array([f, 0.0, 0.0])
    hold = np.full((1, k), WELD_EASE)
    tr = be.step(np.array([0]), np.zeros((1, k, m.nu)), hold, force)
    t = k * float(m.opt.timestep)
    a = scene.object_qpos
    moved = tr.qpos[0, -1, a:a + 3] - start[:3]
    expected = f * t * t / (2 * inertia * mass)
    assert moved[0] == pytest.approx(expected, rel=0.03)
    assert abs(moved[1]) < 0.01 * expected and abs(moved[2]) < 0.01 * expected
