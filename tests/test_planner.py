"""The grasp planner and the generate stage: schedule and neighbours, energy terms, epsilon,
collision geometry, de-duplication, and end to end on the Franka and the 5 cm cube (every stored
candidate re-checked with MuJoCo's own collision detection)."""

from __future__ import annotations

import numpy as np
import pytest

from mgg.config import Config, override
from mgg.grippers.primitives import primitive_sdf, primitive_surface_points
from mgg.planner.annealing import Bounds, Schedule, anneal, cooling, descend, ingber_draw, neighbors
from mgg.planner.dedup import dedup, pose_distance
from mgg.planner.energy import ContactEnergy
from mgg.planner.parts import ConvexParts
from mgg.planner.quality import NO_FORCE_CLOSURE, batch_epsilon, grasp_epsilon, spread_contacts
from mgg.planner.samples import GripperSamples

BOX_ID = "cube_5cm"
PRIMITIVES = [("box", [0.01, 0.02, 0.005]), ("sphere", [0.012, 0, 0]), ("capsule", [0.008, 0.015, 0]),
              ("cylinder", [0.01, 0.02, 0]), ("ellipsoid", [0.01, 0.02, 0.015])]


# ----------------------------------------------------------------------------- annealing


def test_schedule_is_graspits():
    s = Schedule.from_config(Config().planner)
    assert s.t0_neighbor == 1e6 and s.k0 == 30000 and s.c_accept == 7 and s.d == 8
    assert s.energy_scale == 1e-6
    assert np.isclose(s.neighbor_temperature(0), 1e6 * np.exp(-7 * 30000 ** (1 / 8)))
    # the chain's steps cover GraspIt!'s 40,000 steps from k0
    assert np.isclose(s.k(s.steps), 30000 + 40000)
    t = s.accept_temperature(np.arange(s.steps))
    assert np.all(np.diff(t) < 0)
    assert np.isclose(cooling(2.0, 1.0, 1.0, 1.0), 2.0 * np.exp(-1.0))


def test_ingber_draw_is_symmetric_bounded_and_heavy_tailed():
    rng = np.random.default_rng(0)
    u = rng.random(200000)
    y = ingber_draw(u, 1e-5)
    assert np.abs(y).max() <= 1.0 + 1e-12
    assert abs(np.mean(y > 0) - 0.5) < 0.01
    # log-uniform magnitudes between T and 1: about half below sqrt(T), some above 0.1
    assert 0.4 < np.mean(np.abs(y) < np.sqrt(1e-5)) < 0.6
    assert np.mean(np.abs(y) > 0.1) > 0.1
    # exactly the formula T * ((1 + 1/T)^|2u-1| - 1)
    t = 0.3
    v = np.abs(2 * u[:5] - 1)
    assert np.allclose(np.abs(ingber_draw(u[:5], t)), t * ((1 + 1 / t) ** v - 1))


def test_neighbours_stay_in_range_and_wrap_circular_variables():
    b = Bounds(lower=np.array([0.0, -np.pi]), upper=np.array([1.0, np.pi]),
               jump=np.array([5.0, np.pi]), circular=np.array([False, True]))
    rng = np.random.default_rng(1)
    x = np.tile([0.99, 3.1], (5000, 1))
    nb = neighbors(x, b, 0.5, rng)
    assert np.all(nb >= b.lower) and np.all(nb <= b.upper)
    assert np.any(nb[:, 1] < 0)  # wrapped past +pi


@pytest.mark.parametrize("name", ["franka", "shadow"])
def test_search_state_encodes_and_decodes_palm_poses(name):
    from mgg.grippers.kinematics import Kinematics
    from mgg.grippers.registry import get_gripper
    from mgg.planner.search import facing_poses, make_space
    from mgg.transforms import random_rotations

    kin = Kinematics(get_gripper(name))
    space = make_space(kin, np.array([0.01, 0, 0.02]), np.full(3, 0.05), reach=0.2)
    rng = np.random.default_rng(5)
    T = np.tile(np.eye(4), (200, 1, 1))
    T[:, :3, :3] = random_rotations(rng, 200)
    T[:, :3, 3] = rng.uniform(-0.1, 0.1, size=(200, 3))
    di = [kin.joint_names.index(n) for n in kin.driven_names]
    qd = rng.uniform(kin.lower[di], kin.upper[di], size=(200, len(di)))
    x = space.encode(T, qd)
    assert np.all(x >= space.bounds.lower) and np.all(x <= space.bounds.upper)
    assert np.allclose(space.palm_T(x), T, atol=1e-9)
    # the base pose puts the palm frame where the state says
    fk = kin.forward(kin.full_from_driven(space.driven(x)), space.base_T(x))
    assert np.allclose(kin.palm_T(fk), T, atol=1e-9)
    if space.eigen_basis is None:
        assert np.allclose(space.driven(x), qd)
    # facing poses look at the surface point along the inward normal
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    P = facing_poses(np.zeros((50, 3)), n, np.full(50, 0.03), rng.uniform(-3, 3, 50))
    assert np.allclose(P[:, :3, 2], -n) and np.allclose(P[:, :3, 3], 0.03 * n)
    assert np.allclose(np.linalg.det(P[:, :3, :3]), 1.0)


def _quadratic(x):
    e = (x**2).sum(axis=1) * 1e3
    legal = x[:, 0] > -0.5  # part of the space is illegal
    return e, legal


def test_zero_temperature_annealing_never_raises_the_energy():
    rng = np.random.default_rng(2)
    b = Bounds(lower=-np.ones(3), upper=np.ones(3), jump=np.full(3, 0.5),
               circular=np.zeros(3, bool))
    x0 = rng.uniform(-0.4, 1, size=(64, 3))
    sched = Schedule(t0_accept=0.0, steps=60)
    seen = []

    def evaluate(x):
        return _quadratic(x)

    energies = []
    res = anneal(x0, evaluate, b, sched, rng, tries=10,
                 callback=lambda i, x, e: (energies.append(e.copy()), seen.append(x.copy())))
    e = np.array(energies)
    e0, _ = _quadratic(x0)
    assert np.all(np.diff(np.vstack([e0, e]), axis=0) <= 1e-12)
    assert np.all(res.energy <= e0)
    assert np.all(seen[-1][:, 0] > -0.5)  # never moved into the illegal region
    assert res.energy.mean() < 0.5 * e0.mean()


def test_descent_lowers_the_energy_of_legal_states_and_stays_legal():
    b = Bounds(lower=-np.ones(3), upper=np.ones(3), jump=np.full(3, 0.5),
               circular=np.zeros(3, bool))
    rng = np.random.default_rng(3)
    x0 = rng.uniform(-0.4, 1, size=(64, 3))
    e0, _ = _quadratic(x0)
    res = descend(x0, e0, _quadratic, lambda x: _quadratic(x)[0], b, iterations=8)
    e, legal = _quadratic(res.x)
    assert np.all(legal) and np.allclose(e, res.energy)
    assert np.all(res.energy <= e0) and res.energy.mean() < 0.5 * e0.mean()
    # three trial steps and one difference per variable per state and iteration, at most
    assert res.evaluations <= 8 * 64 * (3 + 3)
    again = descend(x0, e0, _quadratic, lambda x: _quadratic(x)[0], b, iterations=8)
    assert np.array_equal(again.x, res.x)  # deterministic
    # a state with no legal energy is left alone
    e_inf = e0.copy()
    e_inf[0] = np.inf
    out = descend(x0, e_inf, _quadratic, lambda x: _quadratic(x)[0], b, iterations=3)
    assert np.array_equal(out.x[0], x0[0])


def test_positive_temperature_can_go_uphill():
    rng = np.random.default_rng(3)
    b = Bounds(lower=-np.ones(2), upper=np.ones(2), jump=np.full(2, 0.5), circular=np.zeros(2, bool))
    x0 = np.zeros((200, 2))
    sched = Schedule(t0_accept=1e6, c_accept=0.0, steps=3, energy_scale=1e-3)  # hot: T = 1e6
    res = anneal(x0, _quadratic, b, sched, rng)
    assert np.any(res.energy > 0)


# ----------------------------------------------------------------------------- energy, quality


def _sphere_sdf(radius):
    def query(p):
        r = np.linalg.norm(p, axis=1)
        return r - radius, p / r[:, None]
    return query


def test_contact_energy_terms_in_graspit_units():
    energy = ContactEnergy(weights={"distance": 1.0, "alignment": 50.0})
    sdf = _sphere_sdf(0.05)
    # contact 10 mm outside the sphere on +x, normal pointing at the centre: 10 mm, aligned
    pts = np.array([[[0.06, 0, 0]]])
    res = energy(pts, np.array([[[-1.0, 0, 0]]]), sdf)
    assert np.isclose(res.terms["distance"][0], 10.0)
    assert np.isclose(res.terms["alignment"][0], 0.0)
    assert np.isclose(res.total[0], 10.0)
    assert np.isclose(res.contact_distance[0, 0], 0.01)
    # normal tangent to the sphere: misalignment 1 - cos 90 = 1, weighted 50
    res = energy(pts, np.array([[[0, 1.0, 0]]]), sdf)
    assert np.isclose(res.terms["alignment"][0], 50.0)
    # pointing away: 50 * 2; the mean over contacts
    two = np.array([[[0.06, 0, 0], [0.05, 0, 0]]])
    res = energy(two, np.array([[[1.0, 0, 0], [-1.0, 0, 0]]]), sdf)
    assert np.isclose(res.terms["alignment"][0], 50.0)
    assert np.isclose(res.terms["distance"][0], 5.0)


def test_epsilon_of_force_closure_and_of_its_absence():
    a = 0.025
    faces = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    eps6 = grasp_epsilon(faces * a, -faces, np.zeros(3), a)
    assert eps6 > 0.1
    # two antipodal point contacts cannot resist a torque about the line through them
    assert grasp_epsilon(faces[:2] * a, -faces[:2], np.zeros(3), a) == NO_FORCE_CLOSURE
    # all contacts on one face pushing the same way: no closure
    pad = np.array([[0.01, 0.01, a], [-0.01, 0.01, a], [0.01, -0.01, a], [-0.01, -0.01, a]])
    assert grasp_epsilon(pad, np.tile([0, 0, -1.0], (4, 1)), np.zeros(3), a) == NO_FORCE_CLOSURE
    # two opposing pads of 4 contacts each: closure, weaker than six faces
    pads = np.concatenate([pad, pad * [1, 1, -1]])
    nrm = np.concatenate([np.tile([0, 0, -1.0], (4, 1)), np.tile([0, 0, 1.0], (4, 1))])
    eps_pads = grasp_epsilon(pads, nrm, np.zeros(3), a)
    assert 0 < eps_pads < eps6
    # more friction, better grasp
    assert grasp_epsilon(pads, nrm, np.zeros(3), a, mu=1.0) > eps_pads


def test_lp_force_closure_agrees_with_the_hull():
    from mgg.planner.quality import LP_BATCH, epsilon_l1, force_closure

    rng = np.random.default_rng(7)
    sets = []
    for i in range(2 * LP_BATCH + 5):  # more than one batch
        w = rng.normal(size=(int(rng.integers(8, 40)), 6))
        if i % 3 == 0:
            w[:, 0] = np.abs(w[:, 0]) + 0.01  # all on one side of a hyperplane: no closure
        sets.append(w)
    sets.append(np.zeros((10, 6)))  # rank-deficient
    sets.append(rng.normal(size=(5, 6)))  # too few to enclose the origin
    flat = rng.normal(size=(12, 6))
    flat[:, 5] = 1.0  # on an affine hyperplane that misses the origin (the LP alone is infeasible)
    sets.append(flat)
    lp = force_closure(sets)
    hull = np.array([epsilon_l1(w) > 0 for w in sets])
    assert np.array_equal(lp, hull)
    assert 0 < lp.sum() < len(sets)
    # joggled hulls give the same epsilon as exact merging, to round-off
    for w in (w for w, c in zip(sets, lp, strict=True) if c):
        assert np.isclose(epsilon_l1(w, joggle=True), epsilon_l1(w), rtol=1e-6, atol=1e-9)


def _patch(centre, u, v, h=0.008):
    """Four contacts of a square patch (2h wide) around centre, spanned by unit vectors u, v."""
    c, u, v = (np.asarray(x, float) for x in (centre, u, v))
    return np.array([c + h * (su * u + sv * v) for su in (-1, 1) for sv in (-1, 1)])


def test_three_finger_cube_grasp_has_closure_one_face_has_not():
    a = 0.025
    # thumb on +x, two fingers side by side on -x, a third patch on +y: a Barrett-like grasp
    thumb = _patch([a, 0, 0], [0, 1, 0], [0, 0, 1])
    pair = np.concatenate([_patch([-a, -0.012, 0], [0, 1, 0], [0, 0, 1], 0.004),
                           _patch([-a, 0.012, 0], [0, 1, 0], [0, 0, 1], 0.004)])
    side = _patch([0, a, 0], [1, 0, 0], [0, 0, 1], 0.004)
    pts = np.concatenate([thumb, pair, side])
    nrm = np.concatenate([np.tile([-1.0, 0, 0], (4, 1)), np.tile([1.0, 0, 0], (8, 1)),
                          np.tile([0, -1.0, 0], (4, 1))])
    assert grasp_epsilon(pts, nrm, np.zeros(3), a, edges=4) > 0.01
    # the same contacts, all on the thumb's face: -1
    one = pts.copy()
    one[:, 0] = a
    assert grasp_epsilon(one, np.tile([-1.0, 0, 0], (16, 1)), np.zeros(3), a, edges=4) == NO_FORCE_CLOSURE
    # the batched form gives the same values and -1 for a grasp with too few touching contacts
    both = np.stack([pts, one])
    nn = np.stack([nrm, np.tile([-1.0, 0, 0], (16, 1))])
    touch = np.ones((2, 16), bool)
    eps = batch_epsilon(both, nn, touch, np.zeros(3), a, edges=4)
    assert eps[0] > 0.01 and eps[1] == NO_FORCE_CLOSURE
    touch[0, 2:] = False
    assert batch_epsilon(both, nn, touch, np.zeros(3), a, edges=4)[0] == NO_FORCE_CLOSURE


def test_spread_contacts_start_at_the_closest_and_reach_the_patch_corners():
    g = np.stack(np.meshgrid(np.linspace(0, 0.01, 6), np.linspace(0, 0.01, 6)), -1).reshape(-1, 2)
    pts = np.concatenate([g, np.zeros((len(g), 1))], axis=1)[None]  # (1, 36, 3)
    dist = np.full((1, 36), 0.002)
    dist[0, 14] = 0.0005  # the closest sample, inside the patch
    dist[0, 30:] = 0.01  # one row too far to touch
    idx, ok = spread_contacts(pts, dist, 0.003, k=4)
    assert ok.all() and idx[0, 0] == 14
    picked = pts[0, idx[0, 1:], :2]
    corners = {(0.0, 0.0), (0.01, 0.0), (0.0, 0.008), (0.01, 0.008)}
    assert all(tuple(np.round(p, 6)) in corners for p in picked)
    assert not np.isin(idx, np.arange(30, 36)).any()
    # nothing within the threshold: nothing picked
    assert not spread_contacts(pts, dist + 0.01, 0.003)[1].any()


# ----------------------------------------------------------------------------- collision geometry


@pytest.mark.parametrize("gtype,size", PRIMITIVES)
def test_primitive_samples_lie_on_the_surface(gtype, size):
    pts = primitive_surface_points(gtype, np.array(size, float), 0.003)
    sd = primitive_sdf(gtype, np.array(size, float), pts)
    assert len(pts) >= 12 and np.abs(sd).max() < 1e-9


@pytest.mark.parametrize("gtype,size", PRIMITIVES)
def test_primitive_signed_distance_matches_mujoco(gtype, size):
    mujoco = pytest.importorskip("mujoco")
    size = np.array(size, float)
    xml = f"""<mujoco><worldbody>
      <geom name="g" type="{gtype}" size="{' '.join(str(s) for s in size[size > 0])}"/>
      <body name="p" pos="0 0 0"><joint type="free"/><geom name="s" type="sphere" size="1e-4" mass="1"/></body>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for p in rng.uniform(-0.03, 0.03, size=(40, 3)):
        d.qpos[:3] = p
        mujoco.mj_forward(m, d)
        ref = mujoco.mj_geomDistance(m, d, 0, 1, 0.1, None) + 1e-4
        ours = primitive_sdf(gtype, size, p[None])[0]
        assert abs(ours - ref) < 2e-4, (p, ours, ref)


def test_convex_parts_depth_and_two_way_penetration():
    cube = np.array([[x, y, z] for x in (-0.025, 0.025) for y in (-0.025, 0.025) for z in (-0.025, 0.025)])
    parts = ConvexParts([cube])
    d = parts.depth(np.array([[0, 0, 0], [0.02, 0, 0], [0.03, 0, 0]]))
    assert np.allclose(d, [0.025, 0.005, 0.0])
    # a thin plate (3 mm thick, samples 10 mm apart) over the cube
    samples = GripperSamples([("box", np.array([0.02, 0.02, 0.0015]))], spacing=0.01)
    T = np.tile(np.eye(4), (2, 1, 1))[:, None].copy()
    T[0, 0, :3, 3] = [0, 0, 0.0266]  # clear of the top face by 0.1 mm
    T[1, 0, :3, 3] = [0, 0, 0.0255]  # 1 mm into it
    pen = parts.penetration(samples, T)[:, 0]
    assert pen[0] == 0.0 and np.isclose(pen[1], 0.001, atol=1e-9)
    # the cube turned corner-up, the corner 1 mm into the plate halfway between its samples:
    # only the reverse test (the cube's vertex inside the plate) sees it
    from mgg.transforms import axis_angle_to_mat

    a = np.ones(3) / np.sqrt(3)
    R = axis_angle_to_mat(np.cross(a, [0, 0, 1.0]), np.arccos(a[2]))
    corner_up = ConvexParts([cube @ R.T])
    apex = 0.025 * np.sqrt(3)
    Tc = np.eye(4)[None, None].copy()
    Tc[0, 0, :3, 3] = [0.005, 0.005, apex - 0.001 + 0.0015]
    assert corner_up.penetration(samples, Tc, reverse=False)[0, 0] == 0.0
    assert np.isclose(corner_up.penetration(samples, Tc)[0, 0], 0.001, atol=1e-6)


def test_dedup_keeps_the_best_of_each_cluster():
    from mgg.transforms import make_transform

    rng = np.random.default_rng(4)
    base = [make_transform(pos=rng.normal(scale=0.1, size=3)) for _ in range(5)]
    poses = np.array([b for b in base for _ in range(3)])
    poses[1::3, 0, 3] += 1e-4  # near-duplicates
    poses[2::3, 1, 3] += 2e-4
    energy = rng.random(len(poses))
    order = np.argsort(energy)
    keep = dedup(poses, order, radius=0.05, threshold=0.05)
    assert len(keep) == 5
    for k in range(5):
        cluster = np.arange(3 * k, 3 * k + 3)
        assert cluster[np.argmin(energy[cluster])] in keep
    assert pose_distance(poses[0], poses[3], 0.05) > 0.05
    # against previously kept poses: all dropped
    assert len(dedup(poses, order, 0.05, 0.05, kept_T=poses[::3])) == 0


# ----------------------------------------------------------------------------- end to end


def _tiny_cfg(num=24, seed=0):
    return override(Config(), planner__num_candidates=num, planner__chains=48, planner__steps=40,
                    run__seed=seed)


@pytest.fixture(scope="module")
def cube():
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    return prepare_object(find_object(BOX_ID), Config().objects)


@pytest.fixture(scope="module")
def franka_shard(cube, tmp_path_factory):
    from mgg.pipeline.generate import generate_pair

    out = tmp_path_factory.mktemp("gen")
    return generate_pair("franka", cube, _tiny_cfg(), out)


def _mujoco_min_distance(gripper, obj, poses, joints) -> np.ndarray:
    """Signed distance [m] between the gripper's collision geoms and the object's convex parts
    for each grasp, from MuJoCo's mj_geomDistance (negative: penetration)."""
    import mujoco

    from mgg.objects.body import add_object_body
    from mgg.transforms import invert, mat_to_pose, pose_to_mat

    spec = gripper.load_mjspec()
    add_object_body(spec, obj, name="object", free=True, visual=False)
    m = spec.compile()
    d = mujoco.MjData(m)
    obj_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    obj_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == obj_body]
    grip_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != obj_body
                  and (m.geom_contype[g] or m.geom_conaffinity[g])]
    jadr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
    out = []
    for pose, q in zip(poses, joints, strict=True):
        T_base_in_obj = pose_to_mat(pose) @ invert(gripper.T_palm_in_base)
        d.qpos[: len(q)] = q
        d.qpos[jadr: jadr + 7] = mat_to_pose(invert(T_base_in_obj))
        mujoco.mj_forward(m, d)
        out.append(min(mujoco.mj_geomDistance(m, d, a, b, 0.02, None)
                       for a in grip_geoms for b in obj_geoms))
    return np.array(out)


def test_generate_shard_has_every_field_and_the_config(franka_shard):
    from mgg.io import schema
    from mgg.io.shards import read_shard

    data = read_shard(franka_shard)
    assert data.stage == "generate" and data.gripper == "franka" and data.object_id == BOX_ID
    assert data.num_grasps == 24
    for f in schema.REQUIRED["generate"]:
        assert f.name in data.grasps
    g = data.grasps
    assert np.allclose(np.linalg.norm(g["pose"][:, 3:], axis=1), 1.0)
    assert np.allclose(g["energy"], g["energy_distance"] + g["energy_alignment"])
    assert g["contact_distance"].shape == (24, 10)
    assert np.all((g["epsilon"] == -1) | (g["epsilon"] > 0))
    assert data.joint_names == ["finger_joint1", "finger_joint2"] and data.joint_units == ["m", "m"]
    assert data.object["id"] == BOX_ID and data.gripper_info["name"] == "franka"
    assert "[planner]" in data.config and "num_candidates = 24" in data.config
    lo, hi = np.array([0.0, 0.0]), np.array([0.04, 0.04])
    assert np.all(g["joints"] >= lo - 1e-12) and np.all(g["joints"] <= hi + 1e-12)


def test_stored_candidates_are_collision_free_in_mujoco(franka_shard, cube):
    from mgg.grippers.registry import get_gripper
    from mgg.io.shards import read_shard

    g = read_shard(franka_shard).grasps
    dist = _mujoco_min_distance(get_gripper("franka"), cube, g["pose"], g["joints"])
    margin = Config().planner.collision_margin
    assert dist.min() > -(margin + 0.0001), dist.min()
    # and the check can fail: the same grasps pushed 5 mm toward the object penetrate
    from mgg.transforms import pose_to_mat

    T = pose_to_mat(g["pose"])
    T[:, :3, 3] += T[:, :3, 2] * 0.01
    from mgg.transforms import mat_to_pose

    assert _mujoco_min_distance(get_gripper("franka"), cube, mat_to_pose(T), g["joints"]).min() < -0.003


@pytest.mark.parametrize("name", ["shadow", "robotiq3f"])
def test_hand_candidates_are_collision_free_and_closed(name, cube):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner

    gripper = get_gripper(name)
    cfg = override(Config(), planner__chains=24, planner__steps=20).planner
    planner = GraspPlanner(gripper, cube, cfg)
    assert planner.space.eigen_basis is not None  # searched in eigengrasp amplitudes
    cand = planner.plan(8, np.random.default_rng(0))
    assert len(cand) == 8
    dist = _mujoco_min_distance(gripper, cube, cand["pose"], cand["joints"])
    assert dist.min() > -(cfg.collision_margin + 0.0001)
    # closing moved the fingers from the planned posture, and something touches
    assert np.any(np.abs(cand["joints"] - cand["pregrasp_joints"]) > 1e-3)
    assert np.all(np.abs(cand["contact_distance"]).min(axis=1) < 0.01)


def test_barrett_cube_candidates_reach_force_closure(cube):
    """Epsilon is taken where the links touch the object: the Barrett's capsule phalanges touch
    a cube face with their sides or tips, often a centimetre from the nearest virtual contact
    (with the virtual contacts alone, 0 of 40 candidates had epsilon > 0)."""
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner

    cfg = override(Config(), planner__chains=48, planner__steps=30).planner
    planner = GraspPlanner(get_gripper("barrett"), cube, cfg)
    cand = planner.plan(30, np.random.default_rng(0))
    assert len(cand) == 30
    assert np.all((cand["epsilon"] == NO_FORCE_CLOSURE) | (cand["epsilon"] > 0))
    assert np.mean(cand["epsilon"] > 0) >= 0.15
    # the contacts lie on the object surface and point into it
    from mgg.transforms import pose_to_mat

    base = pose_to_mat(cand["pose"]) @ np.linalg.inv(planner.gripper.T_palm_in_base)
    pts, nrm, touch = planner.touching_contacts(base, cand["joints"][:, planner._driven_idx])
    assert touch.any(axis=1).all()
    d, g = cube.sdf.query(pts[touch])
    assert np.abs(d).max() < 0.001
    assert np.all(np.einsum("ij,ij->i", nrm[touch], g) < -0.5)  # edges: the field rounds them


def test_two_finger_starts_straddle_surface_pairs(cube):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner
    from mgg.planner.search import sample_surface

    planner = GraspPlanner(get_gripper("franka"), cube, Config().planner)
    axis, width, mid = planner._jaw
    assert np.isclose(np.linalg.norm(axis), 1.0) and 0.07 < width < 0.09
    rng = np.random.default_rng(3)
    pts, nrm = sample_surface(planner.vertices, planner.faces, 64, rng)
    idx, T = planner._pair_poses(pts, nrm, rng)
    assert len(idx) > 50  # the 5 cm cube fits in the 8 cm opening from every face
    x = planner.space.encode(T, planner.q_open[planner._driven_idx])
    fk = planner.forward(planner.space.base_T(x), planner.space.driven(x))
    cp, _ = planner.kin.contacts(fk)
    d = planner.sdf_distance(cp.reshape(-1, 3)).reshape(cp.shape[:2])
    fa, fb = planner._fingers
    # both pads stand off the cube by the same amount, (opening - 5 cm) / 2
    assert np.allclose(d[:, fa].mean(axis=1), d[:, fb].mean(axis=1), atol=0.002)
    assert np.allclose(d[:, fa].mean(axis=1), (width - 0.05) / 2, atol=0.003)
    # the closing axis is the face normal
    closing = T[:, :3, :3] @ axis
    assert np.allclose(np.abs(np.einsum("ij,ij->i", closing, nrm[idx])), 1.0, atol=1e-6)


def test_pair_grasps_close_on_both_pads_and_skip_kept_poses(cube):
    """Surface-pair grasps: free when open, both pads touch once closed, the same for a seed,
    and a pose near one already kept is not offered again."""
    from mgg.grippers.registry import get_gripper
    from mgg.planner.autograsp import autograsp
    from mgg.planner.planner import AUTOGRASP_MARGIN, GraspPlanner

    cfg = Config().planner
    planner = GraspPlanner(get_gripper("franka"), cube, cfg)
    x, tested = planner.pair_grasps(64, np.random.default_rng(5))
    assert len(x) > 20 and tested >= len(x)
    x2, _ = planner.pair_grasps(64, np.random.default_rng(5))
    assert np.array_equal(x, x2)
    base, q0 = planner.space.base_T(x), planner.space.driven(x)
    assert np.allclose(q0, planner.q_open[planner._driven_idx])
    gT = planner.kin.geom_T(planner.forward(base, q0))
    assert planner.sweep_penetration(gT).max() <= cfg.collision_margin
    q, hit = autograsp(planner.kin, planner.exact_penetration, base, q0, planner.q_close,
                       AUTOGRASP_MARGIN * cfg.collision_margin, steps=cfg.autograsp_steps,
                       dependence=planner.dependence, sweep=planner.sweep_penetration)
    pts, _ = planner.kin.contacts(planner.forward(base, q))
    d = np.abs(planner.sdf_distance(pts.reshape(-1, 3)).reshape(pts.shape[:2]))
    fa, fb = planner._fingers
    both = (d[:, fa].min(axis=1) <= cfg.contact_threshold) & (d[:, fb].min(axis=1) <= cfg.contact_threshold)
    assert both.mean() > 0.9
    # with those poses kept, the same draw offers none of them again
    kept = planner.space.palm_T(x)
    x3, _ = planner.pair_grasps(64, np.random.default_rng(5), kept)
    if len(x3):
        d3 = pose_distance(planner.space.palm_T(x3)[:, None], kept[None], planner.radius)
        assert d3.min() >= cfg.dedup_threshold


def test_closing_with_a_cheap_sweep_ends_exactly_legal(cube):
    """The closing increments may use a test that misses penetration (here: none at all); the
    exact test where the sweep stopped and the bisection still end collision-free."""
    from mgg.grippers.registry import get_gripper
    from mgg.planner.autograsp import autograsp
    from mgg.planner.planner import AUTOGRASP_MARGIN, GraspPlanner

    cfg = Config().planner
    planner = GraspPlanner(get_gripper("barrett"), cube, cfg)
    x0 = planner.initial_states(64, np.random.default_rng(4))
    base, q0 = planner.space.base_T(x0), planner.space.driven(x0)
    margin = AUTOGRASP_MARGIN * cfg.collision_margin
    args = (planner.kin, planner.exact_penetration, base, q0, planner.q_close, margin)
    q_exact, hit_exact = autograsp(*args, steps=10, dependence=planner.dependence)
    q_blind, hit_blind = autograsp(*args, steps=10, dependence=planner.dependence,
                                   sweep=lambda gT, mask: np.zeros(gT.shape[:2]))
    q_sdf, _ = autograsp(*args, steps=10, dependence=planner.dependence, sweep=planner.sweep_penetration)
    for q in (q_exact, q_blind, q_sdf):
        pen = planner.exact_penetration(planner.kin.geom_T(planner.forward(base, q)))
        assert pen.max() <= margin + 1e-12
    assert hit_exact.any() and hit_blind.any()
    # the distance-field sweep stops where the exact one does, nearly always
    assert np.mean(np.abs(q_sdf - q_exact).max(axis=1) < 0.05) > 0.8


def test_a_shortfall_says_why_in_the_stats_and_the_log(cube, caplog):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import REJECTIONS, GraspPlanner

    cfg = override(Config(), planner__chains=16, planner__steps=10, planner__max_rounds=1).planner
    planner = GraspPlanner(get_gripper("franka"), cube, cfg)
    with caplog.at_level("WARNING", logger="mgg.planner.planner"):
        cand = planner.plan(500, np.random.default_rng(0))
    s = cand.stats
    assert len(cand) < 500 and s["requested"] == 500
    # every closed state is either kept or rejected for one reason
    assert s["legal_states"] == len(cand) + s["surplus"] + sum(s[k] for k in REJECTIONS)
    assert "only" in caplog.text and "one finger" in caplog.text and "duplicate" in caplog.text


def test_back_off_moves_penetrating_poses_out_along_the_approach(cube):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import AUTOGRASP_MARGIN, GraspPlanner

    cfg = Config().planner
    planner = GraspPlanner(get_gripper("barrett"), cube, cfg)
    x = planner.initial_states(64, np.random.default_rng(6))
    qd = planner.space.driven(x)
    base = planner.space.base_T(x)
    z = (base @ planner.gripper.T_palm_in_base)[:, :3, 2]


    def pen(b):
        return planner.exact_penetration(planner.kin.geom_T(planner.forward(b, qd))).max(axis=1)

    # each pose pushed toward the object by the first of 1, 2, 3, ... mm that makes it penetrate
    pushed = base.copy()
    for step in range(60):
        trial = base.copy()
        trial[:, :3, 3] += 0.001 * step * z
        first = (pen(trial) > AUTOGRASP_MARGIN * cfg.collision_margin) & np.all(pushed == base, axis=(1, 2))
        pushed[first] = trial[first]
    before = pen(pushed)
    out = planner.back_off(pushed, qd)
    after = pen(out)
    moved = before > AUTOGRASP_MARGIN * cfg.collision_margin
    assert moved.sum() > 5
    assert np.array_equal(out[~moved], pushed[~moved])  # the legal ones stay where they are
    assert np.mean(after[moved] <= AUTOGRASP_MARGIN * cfg.collision_margin) > 0.8
    # only along the approach axis, backwards
    d = np.einsum("ij,ij->i", out[moved, :3, 3] - pushed[moved, :3, 3], z[moved])
    assert np.all(d < 0)
    assert np.allclose(out[:, :3, :3], pushed[:, :3, :3])


def test_penetrating_fingers_are_opened_just_enough(cube):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import AUTOGRASP_MARGIN, GraspPlanner

    cfg = Config().planner
    planner = GraspPlanner(get_gripper("barrett"), cube, cfg)
    margin = AUTOGRASP_MARGIN * cfg.collision_margin
    x = planner.initial_states(64, np.random.default_rng(7))
    base = planner.space.base_T(x)
    qd_open = planner.space.driven(x)
    # the fingers closed a long way (many into the cube), the spread as planned
    qd = qd_open + np.linspace(0.2, 0.9, len(x))[:, None] * (planner.q_close - qd_open)

    def finger_pen(q):
        pen = planner.exact_penetration(planner.kin.geom_T(planner.forward(base, q)))
        moved = planner.dependence[:, planner._closing].any(axis=1)
        return pen[:, moved].max(axis=1)

    before = finger_pen(qd)
    out = planner.open_to_legal(base, qd)
    after = finger_pen(out)
    bad = before > margin
    fixable = bad & (finger_pen(qd_open) <= margin)  # free when fully open
    assert fixable.sum() > 5 and (~bad).sum() > 5
    assert np.all(after[fixable] <= margin)
    assert np.array_equal(out[~bad], qd[~bad])  # the free ones as they were
    # only toward open, and not all the way where part of the way is enough
    assert np.all(np.abs(out - qd_open) <= np.abs(qd - qd_open) + 1e-12)
    assert np.any(np.abs(out[fixable] - qd_open[fixable]).max(axis=1) > 1e-3)


def test_grasps_mujoco_refuses_are_eased_back_along_the_closing_path(cube):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner

    cfg = Config().planner
    planner = GraspPlanner(get_gripper("franka"), cube, cfg)
    rng = np.random.default_rng(8)
    x = planner.initial_states(64, rng)
    base = planner.space.base_T(x)
    start = planner.space.driven(x)
    closed = np.broadcast_to(planner.q_close, start.shape).copy()  # fully closed: through the cube
    full = planner.kin.full_from_driven
    mj_closed = planner.mujoco_check.penetration(full(closed), base)
    mj_start = planner.mujoco_check.penetration(full(start), base)
    rows = np.flatnonzero((mj_closed > cfg.collision_margin) & (mj_start <= cfg.collision_margin))
    assert len(rows) > 5
    q, mj = planner._ease(base[rows], start[rows], closed[rows])
    assert np.all(mj <= cfg.collision_margin)
    assert np.allclose(mj, planner.mujoco_check.penetration(full(q), base[rows]))
    # on the path from the start to the closed joints, short of the closed ones
    f = (q - start[rows]) / (closed[rows] - start[rows])
    assert np.allclose(f, f[:, :1]) and np.all((f >= 0) & (f < 1))


def test_kept_franka_candidates_touch_with_both_pads(franka_shard):
    from mgg.io.shards import read_shard

    cd = np.abs(read_shard(franka_shard).grasps["contact_distance"])
    left, right = cd[:, :4].min(axis=1), cd[:, 4:8].min(axis=1)
    worst = np.maximum(left, right)
    # every candidate touches with both pads, within the contact threshold (3 mm)
    assert worst.max() <= Config().planner.contact_threshold
    assert np.median(worst) < 0.0015


def test_same_seed_same_arrays_other_seed_other_arrays(franka_shard, cube, tmp_path):
    from mgg.io.shards import read_shard
    from mgg.pipeline.generate import generate_pair

    a = read_shard(franka_shard).grasps
    b = read_shard(generate_pair("franka", cube, _tiny_cfg(), tmp_path / "again")).grasps
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    c = read_shard(generate_pair("franka", cube, _tiny_cfg(seed=1), tmp_path / "other")).grasps
    assert not np.array_equal(a["pose"], c["pose"])


def test_existing_complete_shard_is_skipped(franka_shard, cube):
    import os

    from mgg.pipeline.generate import generate_pair

    before = os.stat(franka_shard).st_mtime_ns
    assert generate_pair("franka", cube, _tiny_cfg(), franka_shard.parent.parent.parent) == franka_shard
    assert os.stat(franka_shard).st_mtime_ns == before


def test_unknown_gripper_or_object_is_a_clear_error(cube, tmp_path):
    from click.testing import CliRunner

    from mgg.cli.main import cli
    from mgg.errors import UnknownGripper
    from mgg.pipeline.generate import generate_pair

    with pytest.raises(UnknownGripper, match="frnka"):
        generate_pair("frnka", cube, _tiny_cfg(), tmp_path)
    r = CliRunner().invoke(cli, ["generate", "--grippers", "franka", "--objects", "cube_5xm",
                                 "--out", str(tmp_path)])
    assert r.exit_code == 2 and "cube_5xm" in r.output and "cube_5cm" in r.output
    r = CliRunner().invoke(cli, ["generate", "--grippers", "frankaa", "--objects", BOX_ID,
                                 "--out", str(tmp_path)])
    assert r.exit_code == 2 and "frankaa" in r.output and "franka" in r.output


def test_cli_generates_and_then_skips(tmp_path, cube):
    from click.testing import CliRunner

    from mgg.cli.main import cli
    from mgg.io.shards import is_complete, shard_path

    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text("[planner]\nchains = 32\nsteps = 20\n")
    args = ["generate", "--grippers", "franka", "--objects", BOX_ID, "--num", "8", "--seed", "3",
            "--out", str(tmp_path / "run"), "--jobs", "1", "--config", str(cfg_file), "--no-progress"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    p = shard_path(tmp_path / "run", "generate", "franka", BOX_ID)
    assert is_complete(p)
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0 and "1 already complete" in r.output


def test_cli_runs_pairs_in_parallel_processes(tmp_path, cube):
    from click.testing import CliRunner

    from mgg.cli.main import cli
    from mgg.io.shards import is_complete, read_shard, shard_path

    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text("[planner]\nchains = 32\nsteps = 15\n")
    out = tmp_path / "run"
    r = CliRunner().invoke(cli, ["generate", "--grippers", "franka,fetch", "--objects", BOX_ID,
                                 "--num", "6", "--out", str(out), "--jobs", "2",
                                 "--config", str(cfg_file), "--no-progress"])
    assert r.exit_code == 0, r.output
    for g in ("franka", "fetch"):
        p = shard_path(out, "generate", g, BOX_ID)
        assert is_complete(p) and read_shard(p).num_grasps == 6
