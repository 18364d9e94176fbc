"""The fall-off scene of one (gripper, object) pair, built once with MjSpec.

Layout of the world (fixed for every pair, so a grasp only sets state, never recompiles):

- the gripper's ``base`` is fixed in the world, turned so that its canonical palm frame sits
  at the world origin with the palm normal (+Z of the palm frame) along gravity (world -Z):
  gravity pulls the object out of the grasp along the approach direction, the adversarial
  case of the released code. The gripper's own bodies are gravity-compensated (a mounted
  hand's weight is carried by its arm), so closing does not depend on how it is turned;
- the object is a free body (``mgg.objects.body.add_object_body``: its convex parts, the
  prepared mass and inertia). A grasp sets the free joint's qpos from the palm pose in
  the object frame. Its geoms get a higher contact ``priority`` than the gripper's, so the
  object's friction and condim decide every gripper-object contact;
- ``object_anchor`` is a mocap body and ``object_hold`` a weld between it and the object.
  While the fingers close the weld is active and the anchor sits at the object's start
  pose: the object is held still (gravity is balanced by the weld, contact pushes barely
  move it). Releasing is ``data.eq_active[hold] = 0``: state of one MjData, so many
  threads can share one model. ``object_float`` (with ``simulation.float_inertia`` > 1), a
  second weld of zero stiffness, is active while the object floats weightless: it makes
  the object answer forces as if ``float_inertia`` times as heavy.

The MuJoCo options come from :class:`mgg.config.SimulationConfig`; the strings of that
config become MuJoCo enums only in :func:`apply_options`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mgg.config import SimulationConfig
from mgg.errors import SimulationError
from mgg.transforms import invert, mat_to_pose, pose_to_mat

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

log = logging.getLogger(__name__)

OBJECT_BODY = "object"
ANCHOR_BODY = "object_anchor"
HOLD_WELD = "object_hold"
FLOAT_WELD = "object_float"
PALM_SITE = "palm"
SENSOR_PREFIX = "mgg_contact_"

#: palm frame in the world: origin at 0, palm +Z along world -Z (a half turn about X)
T_PALM_IN_WORLD = np.array([[1.0, 0.0, 0.0, 0.0],
                            [0.0, -1.0, 0.0, 0.0],
                            [0.0, 0.0, -1.0, 0.0],
                            [0.0, 0.0, 0.0, 1.0]])

# weld holding the object during closing: near-rigid (impedance 0.9999); the time constant
# is kept at >= 2 timesteps for stability (MuJoCo's rule), see constraint_solref
_HOLD_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
# gripper-object contacts (the object's geoms have priority, so these decide): a time
# constant of 2 timesteps and a high impedance keep finger penetration around a millimetre
# against a 70 N servo with a heavy geared (armature) finger
_CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
_MAX_IMPEDANCE = 0.9999  # MuJoCo's upper bound on solimp's d


def _enums() -> dict[str, dict[Any, Any]]:
    import mujoco

    return {
        "cone": {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
                 "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL},
        "integrator": {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                       "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                       "Euler": mujoco.mjtIntegrator.mjINT_EULER,
                       "RK4": mujoco.mjtIntegrator.mjINT_RK4},
        "solver": {"Newton": mujoco.mjtSolver.mjSOL_NEWTON,
                   "CG": mujoco.mjtSolver.mjSOL_CG,
                   "PGS": mujoco.mjtSolver.mjSOL_PGS},
    }


def apply_options(option: Any, cfg: SimulationConfig) -> None:
    """Set MuJoCo options (an ``MjSpec.option`` or ``MjModel.opt``) from the config.

    The one place where the config's strings become MuJoCo enums. Multi-point CCD is on by
    default in mujoco 4.x; ``cfg.multiccd = False`` turns it off (measured: same outcomes on
    box grasps, fewer contacts, faster steps; see the README).
    """
    import mujoco

    enums = _enums()
    option.timestep = cfg.timestep
    option.gravity = np.array([0.0, 0.0, -cfg.gravity])
    option.cone = int(enums["cone"][cfg.cone])
    option.integrator = int(enums["integrator"][cfg.integrator])
    option.solver = int(enums["solver"][cfg.solver])
    option.impratio = cfg.impratio
    option.iterations = cfg.iterations
    option.noslip_iterations = cfg.noslip_iterations
    flags = int(option.disableflags)
    bit = int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    option.disableflags = (flags & ~bit) if cfg.multiccd else (flags | bit)


def constraint_solref(cfg: SimulationConfig) -> tuple[float, float]:
    """solref of the hold weld: a time constant of 2 timesteps (at least 4 ms; MuJoCo's
    stability rule), critically damped."""
    return (max(2.0 * cfg.timestep, 0.004), 1.0)


def contact_solref(cfg: SimulationConfig, mass: float) -> tuple[float, float]:
    """solref of the object's contacts (see :func:`contact_solimp`): the 2-timestep time
    constant, times sqrt(mass / contact_mass) for an object heavier than ``contact_mass``."""
    tc, ratio = constraint_solref(cfg)
    if cfg.contact_mass > 0 and mass > cfg.contact_mass:
        tc *= math.sqrt(mass / cfg.contact_mass)
    return (tc, ratio)


def pyramid_scale(cfg: SimulationConfig) -> float:
    """Factor on the object's friction coefficients (sliding, torsional, rolling) in MuJoCo.

    An elliptic cone is Coulomb's: the friction forces and moments, each over its
    coefficient, lie in a ball of radius the normal force. MuJoCo's pyramidal cone (edges at
    +-mu along each of the condim - 1 friction directions) bounds their sum of absolute values
    instead: a pyramid inside that ball, touching it on the axes and sqrt(condim - 1) times
    smaller between them, where a grasp that both slides and twists needs its friction.
    ``pyramid_friction = "circumscribed"`` scales the coefficients by sqrt(condim - 1), so the
    pyramid contains the cone; "inscribed" (and any elliptic cone) keeps them (1)."""
    if cfg.cone == "pyramidal" and cfg.pyramid_friction == "circumscribed":
        return math.sqrt(int(cfg.condim) - 1)
    return 1.0


def contact_solimp(cfg: SimulationConfig, mass: float) -> tuple[float, ...]:
    """solimp of the object's contacts: with :func:`contact_solref`, one stiffness in force
    terms for every object.

    MuJoCo's contacts are soft in acceleration terms: under one force, a light object sinks,
    slides and turns more than a heavy one (a 12 g object 200 times more than a 2.5 kg one),
    so a heavier object would resist a disturbance better. The depth under a force F is about
    (1 - d) / d * F / (mass * k), with d the impedance and k the stiffness per unit mass
    (1 / time constant^2). An object heavier than ``contact_mass`` gets a longer time constant
    (k x contact_mass / mass); a lighter one a higher impedance ((1 - d) / d x mass /
    contact_mass, at most 0.9999): both sink under a force as a ``contact_mass`` object does
    at the 2-timestep constant, the stiffest that is stable. 0 turns the scaling off.
    """
    dmin, dmax, width, mid, power = _CONTACT_SOLIMP
    if cfg.contact_mass > 0 and mass < cfg.contact_mass:
        s = mass / cfg.contact_mass

        def scaled(d: float) -> float:
            r = (1.0 - d) / d * s
            return min(1.0 / (1.0 + r), _MAX_IMPEDANCE)

        dmin, dmax = scaled(dmin), scaled(dmax)
    return (dmin, dmax, width, mid, power)



@dataclass(eq=False)
class Scene:
    """A compiled fall-off scene and the indices the harness needs.

    All index arrays refer to ``model``. ``joint_qpos`` / ``joint_dof`` are the qpos / qvel
    addresses of the gripper's joints in ``gripper.joint_names`` order; ``act_joint`` maps
    each actuator to its joint's position in that order.
    """

    model: mujoco.MjModel
    gripper: Any  # mgg.grippers.model.Gripper
    object_id: str
    friction: float
    sim: SimulationConfig
    T_base_in_world: np.ndarray  # (4, 4)
    object_body: int
    object_qpos: int  # qpos address of the object's free joint (7 values)
    object_dof: int  # qvel address of the object's free joint (6 values)
    anchor_mocap: int
    hold_eq: int
    float_eq: int  # the float constraint's equality, -1 if none (float_inertia 1)
    joint_qpos: np.ndarray  # (J,) int
    joint_dof: np.ndarray  # (J,) int
    act_joint: np.ndarray  # (A,) int, index into joint_names
    geom_link: np.ndarray  # (ngeom,) int: contact-link index of each geom, -1 if none
    geom_gripper: np.ndarray  # (ngeom,) bool: geom belongs to the gripper
    geom_object: np.ndarray  # (ngeom,) bool: geom belongs to the object
    gripper_dofs: slice  # qvel addresses of every gripper dof (they come before the object's)
    link_names: tuple[str, ...]
    link_sensor: np.ndarray  # (L,) int: sensordata address of each link's contact count
    gripper_sensor: int  # sensordata address: contacts between the gripper and the object
    mindist_sensor: int  # sensordata address: minimum gripper-object distance [m]
    threshold: int
    transfer_threshold: int
    close_target: np.ndarray  # (J,) closing targets (None in the spec: keep the start value)
    close_known: np.ndarray  # (J,) bool, False where the spec gives no closing target
    open_q: np.ndarray  # (J,)
    hold_after_contact: np.ndarray  # (J,) bool, transfer "hold" joints
    squeeze_reach: np.ndarray | None = None  # (A,) labelling: an actuator's target lies at most
    #   this far beyond its joint's start value (the spec's [contact] squeeze); None: no limit
    link_relvel: np.ndarray | None = None  # (L, 6) int: sensordata addresses of the object's
    #   linear [m/s] and angular [rad/s] velocity relative to each contact link's frame
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.gripper.joint_names)

    def object_start_pose(self, palm_pose_in_object: np.ndarray) -> np.ndarray:
        """(7,) world pose of the object frame for a grasp's palm pose in the object frame."""
        T_palm_in_object = pose_to_mat(np.asarray(palm_pose_in_object, dtype=float))
        return mat_to_pose(T_PALM_IN_WORLD @ invert(T_palm_in_object))

    def gravity_direction(self) -> np.ndarray:
        """(3,) unit vector of the model's gravity."""
        g = np.asarray(self.model.opt.gravity, dtype=float)
        return g / np.linalg.norm(g)


def _exclude_fixed_parent_contacts(spec: mujoco.MjSpec, base: Any) -> None:
    """Exclude contacts between ``base`` and its child bodies.

    MuJoCo filters parent-child contacts, except where the parent is welded to the world,
    which a fixed ``base`` is: without this, finger links would rub on the housing they are
    mounted in.
    """
    excluded = {(e.bodyname1, e.bodyname2) for e in spec.excludes}
    for child in base.bodies:
        if (base.name, child.name) in excluded or (child.name, base.name) in excluded:
            continue
        ex = spec.add_exclude()
        ex.bodyname1 = base.name
        ex.bodyname2 = child.name


def _add_contact_sensors(spec: mujoco.MjSpec, base: str, links: tuple[str, ...]) -> None:
    """Contact sensors, so the harness reads contact facts from ``sensordata`` in one go.

    One ``found`` count per contact link (link body vs object), one for the whole gripper
    (the subtree of ``base`` vs object) and the gripper-object minimum distance.
    """
    import mujoco

    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    dist = 1 << int(mujoco.mjtConDataField.mjCONDATA_DIST)
    sensors = [(f"{SENSOR_PREFIX}link_{i}", mujoco.mjtObj.mjOBJ_BODY, n, [found, 0, 1])
               for i, n in enumerate(links)]
    sensors.append((f"{SENSOR_PREFIX}gripper", mujoco.mjtObj.mjOBJ_XBODY, base, [found, 0, 1]))
    sensors.append((f"{SENSOR_PREFIX}mindist", mujoco.mjtObj.mjOBJ_XBODY, base, [dist, 1, 1]))
    for name, objtype, objname, prm in sensors:
        se = spec.add_sensor(name=name)
        se.type = mujoco.mjtSensor.mjSENS_CONTACT
        se.objtype = objtype
        se.objname = objname
        se.reftype = mujoco.mjtObj.mjOBJ_BODY
        se.refname = OBJECT_BODY
        se.intprm = prm
    # the object's velocity relative to each contact link's frame (zero while it moves with
    # the link: a finger that yields carries it without a slip)
    for i, n in enumerate(links):
        for kind, typ in (("relv", mujoco.mjtSensor.mjSENS_FRAMELINVEL),
                          ("relw", mujoco.mjtSensor.mjSENS_FRAMEANGVEL)):
            se = spec.add_sensor(name=f"{SENSOR_PREFIX}{kind}_{i}")
            se.type = typ
            se.objtype = mujoco.mjtObj.mjOBJ_BODY
            se.objname = OBJECT_BODY
            se.reftype = mujoco.mjtObj.mjOBJ_BODY
            se.refname = n


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to this module's logger instead of stderr and MUJOCO_LOG.TXT.

    A warning still sets ``MjData.warning``, which is how a grasp is marked unstable; the text
    only goes to the debug log. A handler the user installed is left alone.
    """
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda msg: log.debug("MuJoCo: %s", msg))


def _gripper_spec(gripper: Any, sim: SimulationConfig) -> tuple[Any, Any, np.ndarray, list[str]]:
    """The gripper's MjSpec with the options applied, its base placed so that the palm frame
    is at the world origin facing along gravity, gravity-compensated; (spec, base,
    T_base_in_world, names of the gripper's bodies)."""
    spec = gripper.load_mjspec()
    apply_options(spec.option, sim)
    base = spec.body("base")
    if base is None:
        raise SimulationError(f"gripper {gripper.name!r}: model has no body 'base'; "
                              f"see the MJCF conventions in the gripper library")
    T_base_in_world = T_PALM_IN_WORLD @ invert(np.asarray(gripper.T_palm_in_base, dtype=float))
    pose = mat_to_pose(T_base_in_world)
    base.pos = pose[:3]
    base.quat = pose[3:]
    gripper_bodies = [b.name for b in spec.bodies if b.name not in ("world", "")]
    for b in spec.bodies:
        if b.name in gripper_bodies:
            b.gravcomp = 1.0
    _exclude_fixed_parent_contacts(spec, base)
    return spec, base, T_base_in_world, gripper_bodies


def _add_object_and_hold(spec: Any, obj: Any, sim: SimulationConfig, mu: float) -> None:
    """The object's free body (contact priority, condim, friction, solref / solimp), the
    mocap anchor and the weld that holds the object to it while the fingers close."""

    from mgg.objects.body import add_object_body

    body = add_object_body(spec, obj, name=OBJECT_BODY, friction=mu)
    for g in body.geoms:  # collision parts (the visual geom does not collide; harmless there)
        g.priority = 1
        g.condim = int(sim.condim)
        fr = np.array(g.friction, dtype=float)
        fr[0] = mu
        g.friction = fr * pyramid_scale(sim)
        g.solref = contact_solref(sim, float(obj.mass))
        g.solimp = contact_solimp(sim, float(obj.mass))
    spec.worldbody.add_body(name=ANCHOR_BODY, mocap=True)
    _object_weld(spec, HOLD_WELD, constraint_solref(sim), _HOLD_SOLIMP)
    if sim.float_inertia > 1:
        # a weld of zero stiffness and damping asks for zero acceleration; its impedance d
        # grants (1 - d) of the acceleration the other forces would give: the object answers
        # them as if 1 / (1 - d) times as heavy (its weight is balanced apart)
        d = min(1.0 - 1.0 / float(sim.float_inertia), _MAX_IMPEDANCE)
        ease = _object_weld(spec, FLOAT_WELD, (-1e-9, 0.0),  # direct form: a_ref = 0
                            (d, d, 0.001, 0.5, 2.0))
        ease.active = False


def _object_weld(spec: Any, name: str, solref: Any, solimp: Any) -> Any:
    """A weld of the object to its anchor at their identity relative pose."""
    import mujoco

    weld = spec.add_equality(name=name)
    weld.type = mujoco.mjtEq.mjEQ_WELD
    weld.objtype = mujoco.mjtObj.mjOBJ_BODY
    weld.name1 = OBJECT_BODY
    weld.name2 = ANCHOR_BODY
    data = np.zeros(len(weld.data))
    data[6] = 1.0  # relative pose: identity (the object coincides with the anchor)
    data[10] = 1.0  # torquescale
    weld.data = data
    weld.solref = list(solref)
    weld.solimp = list(solimp)
    return weld


def _joint_indices(model: Any, gripper: Any) -> tuple[list[int], list[int]]:
    """(joint ids in ``gripper.joint_names`` order, each actuator's position in that order)."""
    import mujoco

    names = list(gripper.joint_names)
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    if min(jid) < 0:
        raise SimulationError(f"gripper {gripper.name!r}: joints {names} not all in the scene")
    act_joint = [jid.index(j) if (j := int(model.actuator_trnid[a, 0])) in jid else -1
                 for a in range(model.nu)]
    if -1 in act_joint:
        raise SimulationError(f"gripper {gripper.name!r}: an actuator does not drive a gripper joint")
    return jid, act_joint


def _geom_masks(model: Any, gripper_bodies: list[str], link_names: tuple[str, ...],
                obj_body: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per geom: its contact-link index (-1 none), gripper geom, object geom (colliding only)."""
    import mujoco

    link_of_body = np.full(model.nbody, -1, dtype=np.int64)
    gripper_body = np.zeros(model.nbody, dtype=bool)
    for i in range(model.nbody):
        n = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)
        if n in gripper_bodies:
            gripper_body[i] = True
        if n in link_names:
            link_of_body[i] = link_names.index(n)
    gb = model.geom_bodyid
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    return (np.where(collide, link_of_body[gb], -1), gripper_body[gb] & collide,
            (gb == obj_body) & collide)


def _closing_targets(gripper: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(closing target, target given in the spec, transfer "hold") per joint."""
    names = list(gripper.joint_names)
    close_target = np.zeros(len(names))
    close_known = np.zeros(len(names), dtype=bool)
    hold = np.zeros(len(names), dtype=bool)
    for i, n in enumerate(names):
        js = gripper.spec.joint(n)
        if js.close is not None:
            close_target[i] = js.close
            close_known[i] = True
        hold[i] = js.transfer == "hold"
    close_q = np.asarray(gripper.close_q(), dtype=float)
    close_target[~close_known] = close_q[~close_known]
    return close_target, close_known, hold


def squeeze_reach(model: Any, squeeze: float | None, sim: SimulationConfig) -> np.ndarray | None:
    """(A,) how far beyond the grasp's joints each actuator's labelling target may lie: the
    offset at which its position servo pushes with ``squeeze`` of its force limit
    (share x force limit / kp; unbounded for an actuator without a force limit or gain).
    None when the gripper closes to its closing targets (no ``squeeze``, or
    ``simulation.label_controller = "close"``)."""
    if squeeze is None or sim.label_controller == "close":
        return None
    kp = np.asarray(model.actuator_gainprm[:, 0], dtype=float)
    limited = np.asarray(model.actuator_forcelimited, dtype=bool) & (kp > 0)
    fmax = np.max(np.abs(np.asarray(model.actuator_forcerange, dtype=float)), axis=1)
    reach = np.full(model.nu, np.inf)
    reach[limited] = squeeze * fmax[limited] / kp[limited]
    return reach


def _sensor_addresses(model: Any, gripper: Any, nlinks: int) -> tuple[np.ndarray, int, int]:
    """sensordata addresses of the per-link contact counts, the gripper's and the distance."""
    import mujoco

    def adr(name: str) -> int:
        return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

    links = np.array([adr(f"{SENSOR_PREFIX}link_{i}") for i in range(nlinks)], dtype=np.int64)
    if np.any(np.diff(links) != 1):  # the harness reads them as one slice
        raise SimulationError(f"gripper {gripper.name!r}: its model has sensors that interleave the "
                              f"harness's contact sensors; remove them")
    return links, adr(f"{SENSOR_PREFIX}gripper"), adr(f"{SENSOR_PREFIX}mindist")


def _relvel_addresses(model: Any, nlinks: int) -> np.ndarray:
    """(L, 6) sensordata addresses of the object's velocity relative to each contact link."""
    import mujoco

    out = np.empty((nlinks, 6), dtype=np.int64)
    for i in range(nlinks):
        for j, kind in enumerate(("relv", "relw")):
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{SENSOR_PREFIX}{kind}_{i}")
            out[i, 3 * j:3 * j + 3] = int(model.sensor_adr[sid]) + np.arange(3)
    return out


def build_scene(gripper: Any, obj: Any, sim: SimulationConfig | None = None,
                friction: float | None = None) -> Scene:
    """Compile the fall-off scene of ``gripper`` and the prepared object ``obj``.

    gripper: a :class:`mgg.grippers.model.Gripper`; obj: a
    :class:`mgg.objects.prepare.PreparedObject`; friction: the object's sliding friction
    (default: ``obj.friction``). Built once per pair; grasps only set state.
    """
    import mujoco

    route_mujoco_warnings()
    sim = sim or SimulationConfig()
    spec, base, T_base_in_world, gripper_bodies = _gripper_spec(gripper, sim)
    mu = float(obj.friction if friction is None else friction)
    _add_object_and_hold(spec, obj, sim, mu)
    link_names = tuple(gripper.spec.contact.links)
    missing = [n for n in link_names if n not in gripper_bodies]
    if missing:
        raise SimulationError(f"gripper {gripper.name!r}: contact links {missing} are not bodies of "
                              f"its model; fix [contact] links in its spec.toml")
    _add_contact_sensors(spec, base.name, link_names)
    try:
        model = spec.compile()
    except ValueError as e:
        raise SimulationError(f"scene of gripper {gripper.name!r} and object {obj.id!r} does not "
                              f"compile: {' '.join(str(e).split())}") from None

    jid, act_joint = _joint_indices(model, gripper)
    obj_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    fj = int(model.body_jntadr[obj_body])
    if fj < 0 or model.jnt_type[fj] != mujoco.mjtJoint.mjJNT_FREE:
        raise SimulationError(f"object {obj.id!r}: its body has no free joint")
    obj_dof = int(model.jnt_dofadr[fj])
    if obj_dof != model.nv - 6:  # the gripper's dofs are 0 .. obj_dof - 1
        raise SimulationError(f"scene of {gripper.name!r}: unexpected dof layout (object dofs at "
                              f"{obj_dof} of {model.nv})")
    geom_link, geom_gripper, geom_object = _geom_masks(model, gripper_bodies, link_names, obj_body)
    close_target, close_known, hold = _closing_targets(gripper)
    link_sensor, gripper_sensor, mindist_sensor = _sensor_addresses(model, gripper, len(link_names))
    anchor_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ANCHOR_BODY)
    scene = Scene(
        model=model, gripper=gripper, object_id=str(obj.id), friction=mu, sim=sim,
        T_base_in_world=T_base_in_world, object_body=obj_body,
        object_qpos=int(model.jnt_qposadr[fj]), object_dof=obj_dof,
        anchor_mocap=int(model.body_mocapid[anchor_id]),
        hold_eq=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, HOLD_WELD),
        float_eq=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, FLOAT_WELD),
        joint_qpos=np.array([model.jnt_qposadr[j] for j in jid], dtype=np.int64),
        joint_dof=np.array([model.jnt_dofadr[j] for j in jid], dtype=np.int64),
        act_joint=np.array(act_joint, dtype=np.int64), geom_link=geom_link,
        geom_gripper=geom_gripper, geom_object=geom_object, gripper_dofs=slice(0, obj_dof),
        link_names=link_names, link_sensor=link_sensor, gripper_sensor=gripper_sensor,
        mindist_sensor=mindist_sensor, threshold=int(gripper.spec.contact.threshold),
        transfer_threshold=int(gripper.spec.contact.transfer_threshold),
        close_target=close_target, close_known=close_known,
        open_q=np.asarray(gripper.open_q(), dtype=float), hold_after_contact=hold,
        squeeze_reach=squeeze_reach(model, gripper.spec.contact.squeeze, sim),
        link_relvel=_relvel_addresses(model, len(link_names)))
    log.debug("scene %s/%s: nq=%d nv=%d ngeom=%d", gripper.name, obj.id, model.nq, model.nv,
              model.ngeom)
    return scene


def palm_normal_in_world(scene: Scene, data: mujoco.MjData | None = None) -> np.ndarray:
    """(3,) the palm site's +Z axis in the world (after ``mj_forward``)."""
    import mujoco

    d = data if data is not None else mujoco.MjData(scene.model)
    if data is None:
        mujoco.mj_forward(scene.model, d)
    sid = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, PALM_SITE)
    if sid < 0:
        return (scene.T_base_in_world @ np.asarray(scene.gripper.T_palm_in_base))[:3, 2]
    return np.asarray(d.site_xmat[sid]).reshape(3, 3)[:, 2].copy()

