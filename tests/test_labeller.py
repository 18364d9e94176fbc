"""The batched labeller: bookkeeping never changes a label, the new statuses, the disturbance
test against friction x squeeze, and label shards that state the physics they came from.

Expectations come from physics: a pinch of two pads squeezing with normal force F each holds
a tangential pull up to 2 mu F; a heavier object never holds better; the chunk length, the
batch size and the threads are bookkeeping and change nothing.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mgg.config import Config, DisturbanceConfig, SimulationConfig, override
from mgg.sim.labeller import PALM_DIRECTIONS, label_batch
from mgg.sim.scene import build_scene

mujoco = pytest.importorskip("mujoco")

BOX = 0.05  # [m] the built-in cube_5cm
CENTRED = np.array([0.0, 0.0, -0.045, 1.0, 0.0, 0.0, 0.0])
OPEN = np.array([0.04, 0.04])
_OBJ: dict = {}


def box(density: float = 100.0, friction: float = 0.5):
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    key = (density, friction)
    if key not in _OBJ:
        cfg = dataclasses.replace(Config().objects, density=density, friction=friction)
        _OBJ[key] = prepare_object(find_object("cube_5cm"), cfg)
    return _OBJ[key]


@pytest.fixture(scope="module")
def franka():
    from mgg.grippers.registry import get_gripper

    return get_gripper("franka")


def poses_around_centre(n: int = 12, seed: int = 3) -> np.ndarray:
    """Pinches around the centred one: some hold, some slip off the edge, some miss."""
    rng = np.random.default_rng(seed)
    p = np.tile(CENTRED, (n, 1))
    p[:, 0] = rng.uniform(-0.02, 0.02, n)
    p[:, 1] = rng.uniform(-0.006, 0.006, n)
    p[:, 2] = -rng.uniform(0.03, 0.085, n)  # cube centre 30-85 mm in front of the palm
    ang = rng.uniform(-0.8, 0.8, n)  # turned about the approach axis
    p[:, 3], p[:, 6] = np.cos(ang / 2), np.sin(ang / 2)
    return p


def test_check_interval_batch_and_threads_change_no_label(franka):
    poses = poses_around_centre()
    joints = np.tile(OPEN, (len(poses), 1))
    dist = DisturbanceConfig(rate=200.0, cap=20.0)
    ref = None
    for every, batch, jobs in ((1, 64, 1), (2, 3, 1), (5, 64, 2), (10, 1, 1), (37, 5, 2)):
        sim = dataclasses.replace(SimulationConfig(), check_every=every, batch=batch)
        r = label_batch(build_scene(franka, box(), sim), poses, joints, jobs=jobs, disturbance=dist)
        if ref is None:
            ref = r
            assert {"held", "fell"} <= set(r.status), r.status  # the set tells outcomes apart
            continue
        np.testing.assert_array_equal(r.status, ref.status)
        # every rule reads every step: the same fall and slip times, not just within an interval
        np.testing.assert_array_equal(r.fall_time, ref.fall_time)
        np.testing.assert_array_equal(r.slip_time, ref.slip_time)
        np.testing.assert_array_equal(r.contact_joints, ref.contact_joints)
        # the disturbance starts from the state at the step the grasp was held, whatever the
        # chunk: the same forces
        np.testing.assert_array_equal(r.disturbance, ref.disturbance)
        np.testing.assert_array_equal(r.robustness, ref.robustness)


def test_a_gripper_starting_inside_the_object_is_penetrating(franka):
    deep_palm = CENTRED.copy()
    deep_palm[2] = -(BOX / 2 - 0.015)  # the housing's top face (the palm) 15 mm inside the cube
    closed_inside = np.array([0.012, 0.012])  # fingers 13 mm inside each face
    poses = np.array([CENTRED, deep_palm, CENTRED])
    joints = np.array([OPEN, OPEN, closed_inside])
    r = label_batch(build_scene(franka, box()), poses, joints)
    assert r.status.tolist() == ["held", "penetrating", "penetrating"]
    assert r.fall_time.tolist() == [3.0, -1.0, -1.0]
    assert r.penetration[0] < 0.002 < min(r.penetration[1], r.penetration[2])
    # a looser tolerance lets the shallow one through to the test
    sim = dataclasses.replace(SimulationConfig(), max_penetration=0.05)
    r = label_batch(build_scene(franka, box(), sim), poses, joints)
    assert r.status[1] != "penetrating" and r.status[2] != "penetrating"


def _squeeze(scene, q_open) -> float:
    """[N] sum of gripper-object normal forces after 0.5 s of closing on the welded box."""
    from mgg.sim.controller import closing_ctrl, initial_joints, set_start_state

    d = mujoco.MjData(scene.model)
    q = initial_joints(scene, q_open, "label")
    set_start_state(scene, d, q, scene.object_start_pose(CENTRED))
    d.ctrl[:] = closing_ctrl(scene, q)
    mujoco.mj_step(scene.model, d, 250)
    f = np.zeros(6)
    total = 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if scene.geom_object[c.geom1] or scene.geom_object[c.geom2]:
            mujoco.mj_contactForce(scene.model, d, i, f)
            total += f[0]
    return total


@pytest.mark.parametrize("density", [100.0, 3000.0])
def test_disturbance_along_the_pads_is_friction_times_squeeze(franka, density):
    # a pull in the pads' plane (palm x) slides the cube when it exceeds mu (F1 + F2), the
    # sum of both pads' normal forces, whatever the cube's mass; gravity acts across it
    mu = 0.1
    scene = build_scene(franka, box(density, mu), friction=mu)
    squeeze = _squeeze(scene, OPEN)
    dist = DisturbanceConfig(rate=200.0, cap=3 * mu * squeeze)
    r = label_batch(scene, CENTRED[None], OPEN[None], disturbance=dist)
    assert r.status[0] == "held"
    along_x = r.disturbance[0, :2]
    np.testing.assert_allclose(along_x, mu * squeeze, rtol=0.1)
    assert r.robustness[0] == pytest.approx(float(r.disturbance[0].min()))
    # along the pads and the approach axis: friction, not the cap (along the squeeze axis the
    # mirrored fingers' coupling carries the push, up to the cap)
    assert np.all(r.disturbance[0, [0, 1, 4, 5]] < dist.cap)
    # along the approach axis the same friction holds the weight too: pulled out along
    # gravity (+z) it holds mu (F1 + F2) - m g, pushed toward the palm (-z) mu (F1 + F2) + m g
    weight = box(density, mu).mass * 9.81
    np.testing.assert_allclose(r.disturbance[0, 4], mu * squeeze - weight, atol=0.1 * mu * squeeze)
    np.testing.assert_allclose(r.disturbance[0, 5] - r.disturbance[0, 4], 2 * weight,
                               atol=max(0.1 * 2 * weight, 0.5))


def face_on(poses: np.ndarray) -> np.ndarray:
    """The same pinches with the cube not turned about the approach axis: a cube turned by up
    to 46 degrees re-seats between the pads while they close (turning 12-34 degrees and sliding
    6-25 mm in the pinches of seed 5), and where it ends differs with friction and mass, so it
    is another grasp at each setting; a face-on cube stays where it was pinched."""
    p = poses.copy()
    p[:, 3], p[:, 6] = 1.0, 0.0
    return p


@pytest.mark.parametrize(("density", "over"), [(100.0, 1.2), (3000.0, 1.5)])
def test_a_cap_above_the_friction_is_not_held(franka, density, over):
    # with the cap 20-50 % above mu (F1 + F2), the pull along the pads exceeds the friction
    # before the ramp ends, but the cube has slid little by then (the excess over its mass,
    # for the few ms left of the ramp): kept at the cap, it slips, and what it held is the
    # friction, where its slide began, not the cap (without the kept cap: 16.8 and 21.0 N)
    mu = 0.1
    scene = build_scene(franka, box(density, mu), friction=mu)
    squeeze = _squeeze(scene, OPEN)
    dist = DisturbanceConfig(rate=200.0, cap=over * mu * squeeze)
    r = label_batch(scene, CENTRED[None], OPEN[None], disturbance=dist)
    assert r.status[0] == "held"
    np.testing.assert_allclose(r.disturbance[0, :2], mu * squeeze, rtol=0.1)
    assert np.all(r.disturbance[0, :2] < dist.cap)


def test_less_friction_and_more_weight_lower_robustness(franka):
    poses = face_on(poses_around_centre(10, seed=5))
    joints = np.tile(OPEN, (len(poses), 1))
    dist = DisturbanceConfig(rate=200.0, cap=60.0)

    def run(density, mu):
        return label_batch(build_scene(franka, box(density, mu), friction=mu), poses, joints,
                           disturbance=dist)

    base, slippery, heavy = run(100.0, 0.5), run(100.0, 0.2), run(20000.0, 0.5)
    held = base.status == "held"
    assert held.sum() >= 3
    # the same pinch resists less with less friction: every one of them, below the cap
    assert np.all(slippery.robustness[held] < np.minimum(base.robustness[held], dist.cap - 1e-9) + 1e-9)
    assert np.median(slippery.robustness[held]) < np.median(base.robustness[held])
    # a heavier object never holds better
    assert not np.any((heavy.status == "held") & ~held)
    both = held & (heavy.status == "held")
    assert both.any()
    # a grasp that did not hold has no robustness
    assert np.all(base.robustness[~held] == 0.0) and np.all(base.disturbance[~held] == 0.0)


@pytest.mark.parametrize("seed", [5, 6])
def test_a_heavier_object_that_holds_resists_less(franka, seed):
    # the force is taken where the slide began (disturbance.onset = "momentum"): a 2 cm slip
    # is seen later on a 2.5 kg cube than on a 12.5 g one, by when the ramp has grown more;
    # and a slide still going on when the ramp reaches the cap is no hold of the cap
    # (disturbance.hold_time: with seed 6 a 2.5 kg cube slid from 32 N and was at 60 N
    # reported as holding the 60 N cap, more than its 12.5 g one's 47 N)
    poses = face_on(poses_around_centre(10, seed=seed))
    joints = np.tile(OPEN, (len(poses), 1))
    dist = DisturbanceConfig(rate=200.0, cap=60.0)
    light, heavy = (label_batch(build_scene(franka, box(rho)), poses, joints, disturbance=dist)
                    for rho in (100.0, 20000.0))
    both = (light.status == "held") & (heavy.status == "held")
    assert both.sum() >= 3
    assert np.all(heavy.robustness[both] <= light.robustness[both] + 1e-9)


def test_disturbance_directions_are_the_palm_axes(franka):
    from mgg.sim.labeller import Labeller
    from mgg.sim.scene import T_PALM_IN_WORLD

    lab = Labeller(build_scene(franka, box()), disturbance=DisturbanceConfig())
    np.testing.assert_allclose(lab.push, PALM_DIRECTIONS @ T_PALM_IN_WORLD[:3, :3].T)
    # palm +z points along gravity (the approach direction): the fifth direction pulls out
    np.testing.assert_allclose(lab.push[4], [0.0, 0.0, -1.0])


def _generate_shard(tmp_path, franka, obj, poses):
    """A Franka generate shard of ``poses`` (jaws open) on ``obj``, as ``mgg generate`` writes."""
    from mgg.io.shards import ShardData, shard_path, write_shard

    n = len(poses)
    g = {"pose": poses, "joints": np.tile(OPEN, (n, 1)), "energy": np.zeros(n),
         "energy_distance": np.zeros(n), "energy_alignment": np.zeros(n), "epsilon": -np.ones(n),
         "contact_distance": np.zeros((n, 1))}
    return write_shard(shard_path(tmp_path / "g", "generate", "franka", obj.id),
                       ShardData("generate", "franka", obj.id, list(franka.joint_names), ["m", "m"], g,
                                 object=obj.record(), gripper_info=franka.info()))


def test_label_shard_states_the_simulated_object_and_settings(tmp_path, franka):
    from mgg.io.shards import read_shard
    from mgg.pipeline.label import label_pair

    obj = box(100.0)
    gen = _generate_shard(tmp_path, franka, obj, np.tile(CENTRED, (3, 1)))
    cfg = override(Config(), objects__density=3000.0, objects__friction=0.3,
                   simulation__noslip_iterations=3, simulation__float_inertia=2.0,
                   disturbance__enabled=False)
    s = read_shard(label_pair(gen, cfg, tmp_path / "l"))
    assert s.object["density"] == 3000.0 and s.object["friction"] == 0.3
    assert s.object["mass"] == pytest.approx(3000.0 * BOX ** 3, rel=0.02)
    assert s.object["mass"] == pytest.approx(30 * obj.mass, rel=1e-6)
    assert np.allclose(s.object["inertia"], 30 * np.asarray(obj.inertia))
    assert s.attrs["sim_noslip_iterations"] == 3 and s.attrs["sim_cone"] == "elliptic"
    assert s.attrs["sim_pyramid_friction"] == "circumscribed"
    assert s.attrs["sim_float_inertia"] == 2.0 and s.attrs["sim_balance_time"] == cfg.simulation.balance_time
    assert s.attrs["sim_solver"] == "Newton" and s.attrs["physics_dt"] == cfg.simulation.timestep
    assert s.attrs["disturbance_enabled"] == 0
    assert s.attrs["disturbance_onset"] == "momentum" and s.attrs["disturbance_onset_momentum"] > 0
    # without the disturbance test the fall-off fields are the paper protocol's alone
    assert np.all(s.grasps["robustness"] == 0.0) and np.all(s.grasps["disturbance"] == 0.0)


def test_stats_report_robustness_and_penetrating(tmp_path, shard_factory):
    from mgg.io.shards import write_shard
    from mgg.report.stats import compute_stats, tie_share

    d = shard_factory(stage="label", n=40)
    d.grasps["status"][:4] = "penetrating"
    d.grasps["fall_time"][:4] = -1.0
    d.attrs["disturbance_enabled"] = 1
    d.attrs["disturbance_cap"] = 30.0
    write_shard(tmp_path / "label" / "franka" / "box.h5", d)
    (s,) = compute_stats(tmp_path)
    held = d.grasps["status"] == "held"
    assert s.penetrating == 4 and s.robustness.size == int(held.sum())
    assert s.robustness_quantiles().count("/") == 2
    assert tie_share(np.array([30.0, 30.0, 30.0, 1.0, 2.0])) == 60.0
    assert tie_share(np.array([1.0, 1.005, 2.0, 3.0])) == 50.0


def test_transfer_matrix_counts_penetrating_as_failures_and_can_leave_them_out(tmp_path,
                                                                               shard_factory):
    from mgg.io.shards import write_shard
    from mgg.report.matrix import compute_matrix

    d = shard_factory(stage="transfer", n=6)
    d.grasps["fall_time"][:] = [3.0, 3.0, 0.5, -1.0, -1.0, 3.0]
    d.grasps["status"][:] = ["held", "held", "fell", "penetrating", "no_contact", "held"]
    write_shard(tmp_path / "transfer" / "franka" / "box.h5", d)
    plain = compute_matrix(tmp_path)
    assert plain.tried.tolist() == [[6]] and plain.succeeded.tolist() == [[3]]
    reach = compute_matrix(tmp_path, exclude=("penetrating", "no_contact"))
    assert reach.tried.tolist() == [[4]] and reach.succeeded.tolist() == [[3]]


def test_allegro_two_link_pinch_is_a_grasp_not_a_miss():
    # a 20 mm cube off to one side of the Allegro's palm: closing from the open pose, two
    # links (a pinch) touch it and hold it; with a threshold of 3 it is partial_contact (it
    # touched), never no_contact (which means nothing touched)
    from mgg.grippers.registry import get_gripper
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    allegro = get_gripper("allegro")
    cube = prepare_object(find_object("cube_5cm", scale=0.4), Config().objects)
    scene = build_scene(allegro, cube)
    pose = np.array([[0.04, -0.02, -0.02, 1.0, 0.0, 0.0, 0.0]])
    assert scene.threshold == 2
    r = label_batch(scene, pose, None)
    assert r.status[0] == "held" and r.n_contact_links[0] == 2
    scene.threshold = 3
    r = label_batch(scene, pose, None)
    assert r.status[0] == "partial_contact" and r.n_contact_links[0] == 2


def test_balance_time_floats_the_object_before_gravity(franka):
    from mgg.sim.labeller import Labeller

    sim = dataclasses.replace(SimulationConfig(), balance_time=0.1)
    ref = Labeller(build_scene(franka, box(), dataclasses.replace(sim, balance_time=0.0)))
    lab = Labeller(build_scene(franka, box(), sim))
    r0, r = ref.run(CENTRED[None], OPEN[None]), lab.run(CENTRED[None], OPEN[None])
    assert r0.status[0] == r.status[0] == "held"
    # gravity starts 50 steps (0.1 s) later; the grip was reached at the same step
    assert lab.schedule[0]["release"] == ref.schedule[0]["release"] + 50
    assert lab.schedule[0]["float"] == lab.schedule[0]["release"] - 50  # from the weld's release
    assert ref.schedule[0]["float"] == -1
    np.testing.assert_array_equal(r.contact_joints, r0.contact_joints)


def test_simulation_threads_is_the_labels_thread_count_and_changes_no_label(tmp_path, franka):
    from mgg.io.shards import read_shard
    from mgg.pipeline.label import label_pair

    gen = _generate_shard(tmp_path, franka, box(100.0), poses_around_centre(6, seed=2))
    out = {}
    for t in (1, 2):
        cfg = override(Config(), simulation__threads=t, disturbance__enabled=False)
        out[t] = read_shard(label_pair(gen, cfg, tmp_path / f"t{t}"))
        assert out[t].attrs["label_jobs"] == t
    for f in ("status", "fall_time", "slip_time", "contact_joints"):
        np.testing.assert_array_equal(out[1].grasps[f], out[2].grasps[f])


def test_rotation_vector_is_the_turn_between_orientations():
    from scipy.spatial.transform import Rotation

    from mgg.sim import rules

    rng = np.random.default_rng(5)
    r0 = Rotation.random(4, random_state=rng)
    delta = Rotation.from_rotvec(rng.normal(size=(4, 3, 3)).reshape(-1, 3) * 0.5)
    r = r0[np.repeat(np.arange(4), 3)] * delta  # turned about axes of the object's own frame
    q0 = r0.as_quat(scalar_first=True)
    q = r.as_quat(scalar_first=True).reshape(4, 3, 4)
    q[:, 1] *= -1  # the same orientation, the other sign of the quaternion
    got = rules.rotation_vector(q, q0)
    np.testing.assert_allclose(got, delta.as_rotvec().reshape(4, 3, 3), atol=1e-12)
    # its norm is the turn that the slip rule compares
    turn = np.linalg.norm(got, axis=2)
    assert not rules.turned(q, q0, float(turn.max()) + 1e-9).any()
    assert rules.turned(q, q0, float(turn.min()) - 1e-9).all()


def test_steady_windows_keep_every_column_within_its_band():
    from mgg.sim import rules

    x = np.zeros((6, 2))
    x[3, 0] = 0.9  # inside a band of 1 for column 0
    x[5, 1] = 0.2  # outside a band of 0.1 for column 1
    np.testing.assert_array_equal(rules.steady(x, 3, np.array([1.0, 0.1])),
                                  [True, True, True, False])
    np.testing.assert_array_equal(rules.steady(x, 3, np.array([0.5, 1.0])),
                                  [True, False, False, False])
    # against the definition, window by window, for odd and even lengths
    rng = np.random.default_rng(2)
    walk = np.cumsum(rng.normal(size=(240, 5)), axis=0) * 0.01
    band = np.full(5, 0.15)
    for w in (1, 2, 5, 100, 101):
        want = [np.all(np.ptp(walk[r - w + 1:r + 1], axis=0) < band) for r in range(w - 1, 240)]
        np.testing.assert_array_equal(rules.steady(walk, w, band), want)


def test_a_steady_object_ends_its_test_early_with_the_full_tests_label(franka):
    """The steady rule (bands over steady_time, drift kept short of the slip) stops held grasps
    sooner than the rest rule alone, and every label is the full-length test's."""
    poses = poses_around_centre(16, seed=11)
    joints = np.tile(OPEN, (len(poses), 1))
    base = SimulationConfig()
    runs = {}
    for name, changes in (("full", {"rest_time": 0.0, "steady_time": 0.0}),
                          ("rest", {"steady_time": 0.0}), ("steady", {})):
        sim = dataclasses.replace(base, **changes)
        runs[name] = label_batch(build_scene(franka, box(), sim), poses, joints, disturbance=None)
    full, rest, steady = runs["full"], runs["rest"], runs["steady"]
    held = full.status == "held"
    assert 0 < held.sum() < len(poses), full.status
    for r in (rest, steady):
        np.testing.assert_array_equal(r.status, full.status)
        np.testing.assert_array_equal(r.fall_time, full.fall_time)
        np.testing.assert_array_equal(r.slip_time, full.slip_time)
    # a held grasp runs at least the steady window past its release, and stops there or later
    assert (steady.steps[held] <= rest.steps[held]).all()
    assert steady.steps[held].sum() < rest.steps[held].sum() < full.steps[held].sum()
    window = int(round(base.steady_time / base.timestep))
    assert (steady.steps[held] >= window).all()
    # the window spans chunks: with the speed rule off, the steady rule alone ends every held
    # grasp's test early whatever the chunk length, and with the same labels
    for every in (1, 7, 100):
        sim = dataclasses.replace(base, rest_time=0.0, check_every=every)
        r = label_batch(build_scene(franka, box(), sim), poses, joints, disturbance=None)
        np.testing.assert_array_equal(r.status, full.status)
        np.testing.assert_array_equal(r.slip_time, full.slip_time)
        assert (r.steps[held] < full.steps[held]).all(), (every, r.steps[held])
