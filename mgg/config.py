"""Run configuration: TOML files loaded into frozen, validated dataclasses.

A configuration has one section per concern (run, objects, planner, simulation, transfer,
output, executor). Unknown keys and bad values raise :class:`ConfigError` naming the key,
the value and what is allowed. Variants are made with :func:`override` (never by mutation).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mgg import paths
from mgg.errors import ConfigError, NotAllowed, OutOfRange, UnknownKey, WrongType

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: most candidates per pair (the paper: 8,000 per pair) and longest simulated test [s]
MAX_CANDIDATES = 1_000_000
MAX_TEST_TIME = 600.0


def _check_range(section: str, name: str, value: float, lo: float | None = None,
                 hi: float | None = None, lo_open: bool = False) -> None:
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer beyond any float
        finite = False
    bad = (not finite
           or (lo is not None and (value <= lo if lo_open else value < lo))
           or (hi is not None and value > hi))
    if bad:
        raise OutOfRange(f"{section}.{name}", value, lo, hi, lo_open)


OBJECT_SET_FORMATS = ("auto", "builtin", "folder", "gso", "ycb")


@dataclass(frozen=True, kw_only=True)
class ObjectSetConfig:
    """One object source of a run: a set folder (or "builtin"), its layout and its scale.

    A source may name its set instead of its folder (``set``, no ``path``): the folder is then
    the one of that name in ``$MGG_OBJECT_SETS`` ("builtin": the built-in set). Shards store
    their sources this way (:meth:`Config.portable`), so no folder of the writing machine is
    in them.
    """

    path: str = ""
    format: str = "auto"
    scale: float = 1.0
    set: str = ""  # the set's name, where no path is given

    def validate(self, where: str = "run.objects") -> None:
        if not isinstance(self.set, str):
            raise WrongType(f"{where}.set", self.set, "a string", "a set's folder name, e.g. 'gso'")
        if self.set and self.path:
            raise ConfigError(f"{where} gives both path = {self.path!r} and set = {self.set!r}; "
                              "allowed: one of them (a folder, or a set's name to find in $MGG_OBJECT_SETS)")
        if self.set:
            if any(c in self.set for c in "/\\") or self.set.startswith(".") or not self.set.isprintable():
                raise WrongType(f"{where}.set", self.set, "a plain folder name", "e.g. 'gso' or 'ycb'")
        elif not isinstance(self.path, str) or not self.path:
            raise WrongType(f"{where}.path", self.path, "a non-empty string", "'builtin' or a folder")
        if self.format not in OBJECT_SET_FORMATS:
            raise NotAllowed(f"{where}.format", self.format, OBJECT_SET_FORMATS)
        if isinstance(self.scale, bool) or not isinstance(self.scale, (int, float)) or not self.scale > 0:
            raise OutOfRange(f"{where}.scale", self.scale, 0, None, True)


def _object_sets(value: Any) -> str | tuple[ObjectSetConfig, ...]:
    """``run.objects`` as given: a set name or folder (str), or a list of sources, each a table
    ``{path, format, scale}`` (or a plain path)."""
    if isinstance(value, str) or (isinstance(value, tuple) and all(isinstance(v, ObjectSetConfig) for v in value)):
        return value
    if not isinstance(value, (list, tuple)) or not value:
        raise WrongType("run.objects", value, "a set name, a folder or a non-empty list of sources",
                        "'builtin', a folder, or [{ path = '...', format = 'gso', scale = 1.0 }, ...]")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, str):
            v = {"path": v}
        if isinstance(v, ObjectSetConfig):
            v = dataclasses.asdict(v)
        if not isinstance(v, dict):
            raise WrongType(f"run.objects[{i}]", v, "a table", "{ path = '...', format = 'gso', scale = 1.0 }")
        unknown = set(v) - {"path", "format", "scale", "set"}
        if unknown:
            raise UnknownKey(f"run.objects[{i}].{sorted(unknown)[0]}", ("path", "format", "scale", "set"))
        if "path" not in v and "set" not in v:
            raise WrongType(f"run.objects[{i}].path", None, "a non-empty string", "'builtin' or a folder")
        src = ObjectSetConfig(path=v.get("path", ""), format=v.get("format", "auto"),
                              scale=v.get("scale", 1.0), set=v.get("set", ""))
        src.validate(f"run.objects[{i}]")
        out.append(dataclasses.replace(src, scale=float(src.scale)))
    return tuple(out)


def set_name_of(path: str) -> str:
    """The name a set folder is known by on any machine: its folder's name (links followed, as
    the set's listing follows them); a mesh file's folder's. "builtin" stays "builtin"."""
    if path == "builtin":
        return "builtin"
    p = Path(path).expanduser().resolve()
    return (p.parent.name if p.is_file() else p.name) or "set"


def portable_sources(objects: str | tuple[ObjectSetConfig, ...],
                     fmt: str = "auto") -> str | tuple[ObjectSetConfig, ...]:
    """``run.objects`` with every folder replaced by its set's name (``{ set = "gso", ... }``);
    ``fmt``: ``run.object_format``, the layout of a single folder given as a string."""
    if isinstance(objects, str):
        if objects == "builtin":
            return objects
        objects = (ObjectSetConfig(path=objects, format=fmt),)
    out = []
    for src in objects:
        if src.path:
            single_file = src.path != "builtin" and Path(src.path).expanduser().is_file()
            fmt_out = "builtin" if src.path == "builtin" else ("folder" if single_file else src.format)
            src = ObjectSetConfig(set=set_name_of(src.path), format=fmt_out, scale=src.scale)
        out.append(src)
    return tuple(out)


def _exists(objects: str | tuple[ObjectSetConfig, ...]) -> bool:
    paths_ = [objects] if isinstance(objects, str) else [s.path for s in objects]
    return all(p == "builtin" or (p and Path(p).expanduser().exists()) for p in paths_)


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """What to run: which grippers on which objects, and the run seed."""

    grippers: tuple[str, ...] = ("franka", "fetch", "robotiq3f")
    # an object set name or a folder, or a list of sources ({ path, format, scale } each)
    objects: str | tuple[ObjectSetConfig, ...] = "builtin"
    object_ids: tuple[str, ...] = ()  # a subset of the set's ids; empty = all
    object_ids_file: str = ""  # a file of object ids (one a line, # comments): a subset too
    object_format: Literal["auto", "folder", "gso", "ycb"] = "auto"
    seed: int = 0
    allow_mesh_change: bool = False  # label/transfer/show a shard whose object's mesh changed

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", _object_sets(self.objects))

    def validate(self) -> None:
        if not self.grippers:
            raise ConfigError("run.grippers = [] is empty; allowed: a list of gripper names or ['all']")
        _check_range("run", "seed", self.seed, 0, 2**63 - 1)


@dataclass(frozen=True, kw_only=True)
class ObjectsConfig:
    """Object preparation: physical properties, repair, convex decomposition, distance field."""

    density: float = 100.0  # [kg/m^3]
    friction: float = 0.5
    scale: float = 1.0  # applied to every mesh of the set at load
    max_extent: float = 2.0  # [m] a mesh longer than this is taken to be in millimetres
    coacd_threshold: float = 0.05
    coacd_max_parts: int = 32
    coacd_face_budget: int = 5000  # meshes above this are simplified before decomposition
    coacd_seed: int = 0
    coacd_mcts_iterations: int = 60  # CoACD's search effort (its default 150 costs 1.7x, same parts)
    # mesh volume / hull volume at or above which the hull is the one part, without CoACD: a
    # hull within 5.3 % of the mesh's volume; scans of a can and a foam brick measure 0.953 and
    # 0.978, the most convex concave built-in object (the bottle) 0.914 (scripts/bench_prepare.py)
    convex_ratio: float = 0.95
    coacd_time_budget: float = 60.0  # [CPU s] per object; over it: warning, convex hull; 0 = none
    # parts more than this share larger than the mesh are made again, finer (up to twice); 0 = never.
    # Built-in thin walls at 0: bowl +46 %, cup +27 %, mug +14 %, wine glass +59 %; at 0.05: cup
    # +4.9 %, mug +2.1 %, bowl +11.6 % and wine glass +16.8 % (CoACD's 120 and 63 parts, still
    # over), at 21-45 CPU s each (scripts/bench_prepare.py --config defaults --builtin ...)
    coacd_max_volume_error: float = 0.05
    # most vertices of one convex part (an inner hull of the points that shape it most); a scan's
    # hull keeps its noise (2,228 vertices on a real scan, 1,027 on scripts/bench_prepare.py's can);
    # where 256 would keep under 99 % of the hull's volume, twice as many, and so on; 0 = every vertex
    max_hull_vertices: int = 256
    sdf_resolution: int = 64  # voxels along the longest side
    sdf_max_spacing: float = 0.0025  # [m] voxels no larger than this (long objects, thin walls)
    cache_dir: str = ""  # empty: $MGG_CACHE or ~/.cache/mgg

    def validate(self) -> None:
        s = "objects"
        _check_range(s, "density", self.density, 0, None, lo_open=True)
        _check_range(s, "friction", self.friction, 0, 10)
        _check_range(s, "scale", self.scale, 0, None, lo_open=True)
        _check_range(s, "max_extent", self.max_extent, 0, None, lo_open=True)
        _check_range(s, "coacd_threshold", self.coacd_threshold, 0.01, 1)
        _check_range(s, "coacd_max_parts", self.coacd_max_parts, 1, 512)
        _check_range(s, "coacd_face_budget", self.coacd_face_budget, 100, None)
        _check_range(s, "coacd_mcts_iterations", self.coacd_mcts_iterations, 10, 2000)
        _check_range(s, "convex_ratio", self.convex_ratio, 0.5, 1)
        _check_range(s, "coacd_time_budget", self.coacd_time_budget, 0, None)
        _check_range(s, "coacd_max_volume_error", self.coacd_max_volume_error, 0, 10)
        _check_range(s, "max_hull_vertices", self.max_hull_vertices, 0, 100_000)
        if 0 < self.max_hull_vertices < 8:
            raise ConfigError(f"objects.max_hull_vertices = {self.max_hull_vertices!r} is too few for a "
                              "solid part; allowed: 0 (no cap) or at least 8")
        _check_range(s, "sdf_resolution", self.sdf_resolution, 16, 512)
        _check_range(s, "sdf_max_spacing", self.sdf_max_spacing, 0.0002, 0.05)


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """The simulated-annealing contact-energy planner (GraspIt!'s constants as defaults)."""

    num_candidates: int = 8000
    chains: int = 512  # annealing chains run at once, vectorised
    steps: int = 100  # annealing steps per chain (covering schedule_span GraspIt! steps)
    t0: float = 1e6
    k0: int = 30000
    c_neighbor: float = 7.0
    c_accept: float = 7.0
    d: float = 8.0
    energy_scale: float = 1e-6
    max_jump_translation: float = 0.15  # [m]
    weight_distance: float = 1.0  # per mm of contact distance
    weight_alignment: float = 50.0
    dedup_threshold: float = 0.05
    collision_margin: float = 0.0005  # [m] penetration tolerated by the legality check
    schedule_span: int = 40000  # GraspIt! schedule steps the chain's steps cover; 0 = one per step
    neighbor_tries: int = 10  # neighbours drawn per step until one is legal (GraspIt!: 10)
    autograsp_steps: int = 10  # closing increments (then 4 bisections at contact)
    contact_threshold: float = 0.003  # [m] this close touches: geom samples (epsilon), virtual contacts (both fingers)
    quality_friction: float = 0.5  # friction coefficient of the epsilon metric's cones
    friction_edges: int = 4  # edges of each linearised friction cone
    max_rounds: int = 0  # rounds of `chains` chains before giving up on num_candidates; 0 = auto
    states_per_chain: int = 2  # best states kept per chain (one per window of its last half)

    def validate(self) -> None:
        s = "planner"
        # upper bounds: a typo of a few digits is refused, not run for days or out of memory
        _check_range(s, "num_candidates", self.num_candidates, 1, MAX_CANDIDATES)
        _check_range(s, "chains", self.chains, 1, 65536)
        _check_range(s, "steps", self.steps, 1, 1_000_000)
        _check_range(s, "t0", self.t0, 0, None, lo_open=True)
        _check_range(s, "k0", self.k0, 0, None)
        _check_range(s, "d", self.d, 0, None, lo_open=True)
        _check_range(s, "max_jump_translation", self.max_jump_translation, 0, 1, lo_open=True)
        _check_range(s, "dedup_threshold", self.dedup_threshold, 0, 1)
        _check_range(s, "collision_margin", self.collision_margin, 0, 0.01)
        _check_range(s, "schedule_span", self.schedule_span, 0, None)
        _check_range(s, "neighbor_tries", self.neighbor_tries, 1, 1000)
        _check_range(s, "autograsp_steps", self.autograsp_steps, 1, 1000)
        _check_range(s, "contact_threshold", self.contact_threshold, 0, 0.05, lo_open=True)
        _check_range(s, "quality_friction", self.quality_friction, 0, 10, lo_open=True)
        _check_range(s, "friction_edges", self.friction_edges, 3, 64)
        _check_range(s, "max_rounds", self.max_rounds, 0, 1_000_000)
        _check_range(s, "states_per_chain", self.states_per_chain, 1, 100)


@dataclass(frozen=True, kw_only=True)
class SimulationConfig:
    """The MuJoCo fall-off harness used by label and transfer."""

    backend: Literal["mujoco", "warp"] = "mujoco"  # mujoco: MuJoCo's C library on CPU threads
    timestep: float = 0.002  # [s]
    gravity: float = 9.81  # [m/s^2]
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    pyramid_friction: Literal["circumscribed", "inscribed"] = "circumscribed"  # cone = pyramidal:
    #   "circumscribed" scales the object's friction by sqrt(condim - 1), so that the pyramid
    #   contains the elliptic (Coulomb) cone of the object's friction; "inscribed": MuJoCo's own
    #   pyramid of the same coefficients, inside the cone (up to sqrt(condim - 1) weaker)
    impratio: float = 10.0
    integrator: Literal["implicitfast", "implicit", "Euler", "RK4"] = "implicitfast"
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    iterations: int = 100  # constraint solver iterations (MuJoCo's default)
    noslip_iterations: int = 2  # anti-slip solver passes: without them a held object creeps out
    multiccd: bool = True  # multi-point convex contacts: a pad on a mesh face gets 4 points, not 1
    condim: Literal[3, 4, 6] = 4
    test_time: float = 3.0  # [s] a grasp that holds this long gets this fall time
    contact_timeout: float = 1.0  # [s] no contact by then: fall time -1
    fall_distance: float = 0.5  # [m]
    slip_distance: float = 0.02  # [m]
    slip_angle: float = 5.0  # [deg]
    check_every: int = 50  # steps per chunk between the harness's looks (bookkeeping only:
    #                       every rule reads every step, so labels do not depend on it; shorter
    #                       chunks waste fewer steps after a verdict, and cost more Python per step)
    batch: int = 64  # grasps simulated at once (the CPU backend keeps each one's state in an
    #                  array row): more share the per-chunk bookkeeping, labels do not change
    threads: int = 1  # simulation threads per task (0 = every core); worker processes are
    #                   executor.jobs (--jobs), threads within each are this (--threads)
    max_speed: float = 50.0  # [m/s] faster than this is unstable
    max_penetration: float = 0.002  # [m] a gripper starting deeper inside the object: penetrating
    contact_loss_time: float = 0.02  # [s] no gripper contact at any step this long = fallen
    #                                  (a contact lost for a step or two is a flicker)
    settle_time: float = 0.02  # [s] object still held this long after the contact threshold,
    #   so the grip builds; every reaction to a sensed event comes this late (>= 1 step)
    balance_time: float = 0.05  # [s] after the weld lets go, the object floats weightless this
    #   long (the fingers balance it) before gravity acts (0: gravity at once, the paper's)
    float_inertia: float = 5.0  # [x] while the object floats weightless (the balance, or fingers
    #   blocked while closing) it answers forces as if this many times as heavy (MuJoCo: a
    #   zero-stiffness weld of impedance 1 - 1 / float_inertia), so the fingers centre a light
    #   object instead of throwing it; 1: as itself (measured in the README)
    free_when_blocked: bool = True  # fingers stopped by the held object short of the contact
    #   threshold (a mirrored gripper off-centre): let the object float, weightless, until it is reached
    contact_mass: float = 0.0  # [kg] > 0: object contacts as stiff in force terms as this mass's
    #   at a 2-timestep time constant (heavier: time constant x sqrt(mass / contact_mass); lighter:
    #   a higher impedance, scene.contact_solimp); 0 (default, measured in the README): the same
    #   acceleration stiffness for every mass
    transfer_release: Literal["closed", "threshold"] = "closed"  # transfer: gravity acts once
    #   the hand has finished closing (the transfer threshold met and every actuator's joint at its
    #   target or stopped, for settle_time); "threshold": the released code's, settle_time after
    #   the threshold. Either way no later than 2 x settle_time before contact_timeout
    label_controller: Literal["squeeze", "close"] = "squeeze"  # labelling: a gripper whose
    #   spec has a [contact] squeeze closes no further than where each servo pushes with that
    #   share of its force limit ("squeeze"); "close": every gripper drives its joints to the
    #   closing targets (the paper's controller)
    closed_tolerance: float = 0.02  # [share of the joint's range] this close to its target: closed
    closed_speed: float = 0.04  # [joint ranges per s] slower than this: the joint has stopped
    rest_time: float = 0.3  # [s] a held object at rest this long is held: its test stops early
    #                         (0 = always simulate the full test_time)
    rest_speed: float = 0.002  # [m/s, rad/s] an object slower than this is at rest
    rest_joint_speed: float = 0.002  # [m/s or rad/s] ... while every gripper joint is slower than this
    steady_time: float = 0.1  # [s] a held object that has stayed this long within the steady
    #   bands, and whose drift over that time would not carry it to a slip (or, once slipped, a
    #   fall) by the end of the test, is held: its test stops early (0 = off). It ends the test
    #   of objects that swing or creep too little to matter, where rest_speed never would
    steady_band: float = 0.0005  # [m] ... its position within this per axis,
    steady_angle: float = 0.5  # [deg] ... its rotation vector within this per component,
    steady_joint_band: float = 0.001  # [rad or m] ... and every gripper joint within this

    def validate(self) -> None:
        s = "simulation"
        _check_range(s, "timestep", self.timestep, 0, 0.02, lo_open=True)
        _check_range(s, "gravity", self.gravity, 0, None)
        _check_range(s, "impratio", self.impratio, 1, None)
        _check_range(s, "noslip_iterations", self.noslip_iterations, 0, 100)
        _check_range(s, "test_time", self.test_time, 0, MAX_TEST_TIME, lo_open=True)
        _check_range(s, "contact_timeout", self.contact_timeout, 0, MAX_TEST_TIME, lo_open=True)
        _check_range(s, "fall_distance", self.fall_distance, 0, None, lo_open=True)
        _check_range(s, "slip_distance", self.slip_distance, 0, None, lo_open=True)
        _check_range(s, "slip_angle", self.slip_angle, 0, 180, lo_open=True)
        _check_range(s, "check_every", self.check_every, 1, 10000)
        _check_range(s, "max_speed", self.max_speed, 0, None, lo_open=True)
        _check_range(s, "settle_time", self.settle_time, 0, 1)
        _check_range(s, "contact_loss_time", self.contact_loss_time, 0, 1)
        _check_range(s, "iterations", self.iterations, 1, 10000)
        _check_range(s, "balance_time", self.balance_time, 0, 1)
        _check_range(s, "float_inertia", self.float_inertia, 1, 1000)
        _check_range(s, "batch", self.batch, 1, 1_000_000)
        _check_range(s, "threads", self.threads, 0, 1024)
        _check_range(s, "max_penetration", self.max_penetration, 0, 1)
        _check_range(s, "rest_time", self.rest_time, 0, None)
        _check_range(s, "closed_tolerance", self.closed_tolerance, 0, 1, lo_open=True)
        _check_range(s, "contact_mass", self.contact_mass, 0, None)
        _check_range(s, "closed_speed", self.closed_speed, 0, None, lo_open=True)
        _check_range(s, "rest_speed", self.rest_speed, 0, None, lo_open=True)
        _check_range(s, "rest_joint_speed", self.rest_joint_speed, 0, None, lo_open=True)
        _check_range(s, "steady_time", self.steady_time, 0, MAX_TEST_TIME)
        _check_range(s, "steady_band", self.steady_band, 0, 1, lo_open=True)
        _check_range(s, "steady_angle", self.steady_angle, 0, 180, lo_open=True)
        _check_range(s, "steady_joint_band", self.steady_joint_band, 0, 1, lo_open=True)
        if self.settle_time < self.timestep:
            raise ConfigError(f"simulation.settle_time = {self.settle_time!r} is below one timestep "
                              f"({self.timestep!r} s); allowed: at least simulation.timestep")


@dataclass(frozen=True, kw_only=True)
class DisturbanceConfig:
    """The disturbance test after a held fall-off test (beyond the paper).

    From the held state, a force on the object's centre of mass grows at ``rate`` along each
    of six directions (+-x, +-y, +-z of the palm frame) until the object slips (the fall-off
    test's slip rule) or the force has been at ``cap`` for ``hold_time``; the largest force
    held per direction is the label ``disturbance``, the smallest of the six ``robustness``.
    """

    enabled: bool = True
    rate: float = 200.0  # [N/s] force ramp
    cap: float = 150.0  # [N] largest force tried per direction
    # onset "momentum": the force held is the ramp's force when the slide that ended in the slip
    # began, the last step at which the object was still relative to a finger touching it
    # (its momentum relative to the link, m |v| and m r |w| with r its radius of gyration, under
    # onset_momentum); the same excess force builds that momentum as soon on a light object as
    # on a heavy one, while a 2 cm slip is seen later on the heavier, slower one, by when the
    # ramp has grown more. "seen": the force when the slip is seen.
    onset: Literal["momentum", "seen"] = "momentum"
    onset_momentum: float = 0.0005  # [N s]
    # [s] the force is kept at the cap this long: a grasp holds the cap only if the object does
    # not slip under it meanwhile (a heavy object sliding under the ramp can take longer than
    # the ramp to slip 2 cm; it slipped from where its slide began)
    hold_time: float = 0.1

    def validate(self) -> None:
        _check_range("disturbance", "rate", self.rate, 0, None, lo_open=True)
        _check_range("disturbance", "cap", self.cap, 0, 1e5, lo_open=True)
        _check_range("disturbance", "onset_momentum", self.onset_momentum, 0, None, lo_open=True)
        _check_range("disturbance", "hold_time", self.hold_time, 0, 10)


@dataclass(frozen=True, kw_only=True)
class TransferConfig:
    """Moving successful grasps between grippers."""

    per_pair: int = 500  # successful source grasps sampled per object-gripper pair
    min_fall_time: float = 3.0  # [s] a source grasp counts as successful at or above this
    targets: tuple[str, ...] = ()  # empty: every gripper of the run

    def validate(self) -> None:
        _check_range("transfer", "per_pair", self.per_pair, 1, MAX_CANDIDATES)
        _check_range("transfer", "min_fall_time", self.min_fall_time, 0, None)


@dataclass(frozen=True, kw_only=True)
class OutputConfig:
    """Where and how shards are written."""

    dir: str = "runs/default"
    compression: Literal["gzip", "lzf", "none"] = "gzip"

    def validate(self) -> None:
        if not self.dir:
            raise ConfigError("output.dir = '' is empty; allowed: a folder path")


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """How per-pair tasks are mapped: a local process pool or a Ray cluster."""

    kind: Literal["local", "ray"] = "local"
    jobs: int = 0  # local worker processes; 0 = every core
    address: str = ""  # Ray cluster address; empty starts a local Ray instance
    retries: int = 2  # extra tries for a failed task

    def validate(self) -> None:
        _check_range("executor", "jobs", self.jobs, 0, 4096)
        _check_range("executor", "retries", self.retries, 0, 100)


@dataclass(frozen=True, kw_only=True)
class Config:
    """A whole run configuration."""

    run: RunConfig = field(default_factory=RunConfig)
    objects: ObjectsConfig = field(default_factory=ObjectsConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    transfer: TransferConfig = field(default_factory=TransferConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)

    def validate(self) -> Config:
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate()
        return self

    def portable(self) -> Config:
        """This configuration without a path of this machine, as shards store it: object sources
        by their sets' names (:func:`portable_sources`), the object-id file by its file name,
        no cache folder, the default output folder and no cluster address (how and where a
        run ran shapes no shard)."""
        ids_file = Path(self.run.object_ids_file).name if self.run.object_ids_file else ""
        run = dataclasses.replace(self.run, objects=portable_sources(self.run.objects, self.run.object_format),
                                  object_ids_file=ids_file)
        return dataclasses.replace(
            self, run=run, objects=dataclasses.replace(self.objects, cache_dir=""),
            output=dataclasses.replace(self.output, dir=OutputConfig().dir),
            executor=dataclasses.replace(self.executor, address=""))

    def with_sources_of(self, known: Config) -> Config:
        """Where this configuration names its object sets by name (a stored one, see
        :meth:`portable`): ``known``'s folders for them (the run folder's own ``config.toml``)
        if ``known``'s sources are the same sets and their folders are on this machine; else
        this configuration unchanged (the sets are then looked up in ``$MGG_OBJECT_SETS``)."""
        mine, theirs = self.run, known.run
        if isinstance(mine.objects, str) or any(s.path for s in mine.objects):
            return self
        if portable_sources(theirs.objects, theirs.object_format) != mine.objects or not _exists(theirs.objects):
            return self
        ids_file = mine.object_ids_file
        if theirs.object_ids_file and Path(theirs.object_ids_file).name == ids_file:
            ids_file = theirs.object_ids_file
        return dataclasses.replace(self, run=dataclasses.replace(
            mine, objects=theirs.objects, object_format=theirs.object_format, object_ids_file=ids_file))

    def to_shard_toml(self) -> str:
        """The TOML text a shard stores: :meth:`portable`'s, loadable by :func:`load_config`."""
        return self.portable().to_toml()

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples as lists), suitable for TOML or JSON; an object source
        leaves out whichever of ``path`` and ``set`` it does not give."""

        def conv(v: Any) -> Any:
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            if isinstance(v, dict) and "set" in v and "path" in v:
                return {k: x for k, x in v.items() if not (k in ("path", "set") and x == "")}
            return v

        return {f.name: {k: conv(v) for k, v in dataclasses.asdict(getattr(self, f.name)).items()}
                for f in dataclasses.fields(self)}

    def to_toml(self) -> str:
        """The configuration as TOML text, loadable by :func:`load_config`."""
        lines: list[str] = []
        for section, values in self.to_dict().items():
            lines.append(f"[{section}]")
            for k, v in values.items():
                lines.append(f"{k} = {_toml_value(v)}")
            lines.append("")
        return "\n".join(lines)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _coerce(section: str, key: str, value: Any, tp: Any) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert lists to tuples."""
    where = f"{section}.{key}"
    origin = typing.get_origin(tp)
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed or type(value) is not type(allowed[0]) and not (
                isinstance(value, int) and isinstance(allowed[0], int)):
            raise NotAllowed(where, value, allowed)
        return value
    if origin is tuple:
        inner = typing.get_args(tp)[0]
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise WrongType(where, value, "a list", f"a list of {inner.__name__}")
        return tuple(_coerce(section, key, v, inner) for v in value)
    if origin in (typing.Union, types.UnionType) or tp not in _SCALARS:
        return value
    return _SCALARS[tp](where, value)


def _as_bool(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise WrongType(where, value, "a boolean", "true, false")
    return value


def _as_int(where: str, value: Any) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise WrongType(where, value, "an integer")
    return value


def _as_float(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise WrongType(where, value, "a number")
    return float(value)


def _as_str(where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise WrongType(where, value, "a string")
    return value


#: the scalar annotations a config value is checked against, and how
_SCALARS = {bool: _as_bool, int: _as_int, float: _as_float, str: _as_str}


def _build_section(cls: type, section: str, values: dict[str, Any], base: Any = None) -> Any:
    if not isinstance(values, dict):
        raise WrongType(f"[{section}]", values, "a table")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        if key not in names:
            raise UnknownKey(f"{section}.{key}", names)
        kwargs[key] = _coerce(section, key, value, hints[key])
    base = base if base is not None else cls()
    return dataclasses.replace(base, **kwargs)


def config_from_dict(data: dict[str, Any], base: Config | None = None) -> Config:
    """A validated Config from a nested dict; sections and keys left out keep ``base``'s values."""
    base = base or Config()
    hints = typing.get_type_hints(Config)
    sections = {f.name for f in dataclasses.fields(Config)}
    kwargs = {}
    for section, values in data.items():
        if section not in sections:
            raise UnknownKey(f"[{section}]", sections, kind="section")
        kwargs[section] = _build_section(hints[section], section, values, getattr(base, section))
    return dataclasses.replace(base, **kwargs).validate()


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A config file path from a path or the name of a file in ``configs/`` ('quick', 'default')."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    folder = paths.configs_dir()
    for cand in (folder / f"{name_or_path}.toml", folder / str(name_or_path)):
        if cand.is_file():
            return cand
    known = sorted(x.stem for x in folder.glob("*.toml")) if folder.is_dir() else []
    raise ConfigError(f"config {str(name_or_path)!r} not found; give a TOML file path or one of: "
                      + ", ".join(known))


def load_config(name_or_path: str | Path | None = None) -> Config:
    """Load a TOML config file (a path, or a name in ``configs/``); None gives the defaults."""
    if name_or_path is None:
        return Config().validate()
    path = resolve_config_path(name_or_path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a TOML text file (byte {e.start} is not UTF-8); give a "
                          "TOML config file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot be read ({e.strerror or e}); give a TOML config file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    try:
        return config_from_dict(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def override(cfg: Config, **dotted: Any) -> Config:
    """A new Config with ``section__key=value`` overrides (None values are ignored)."""
    data: dict[str, dict[str, Any]] = {}
    for k, v in dotted.items():
        if v is None:
            continue
        section, key = k.split("__", 1)
        data.setdefault(section, {})[key] = list(v) if isinstance(v, tuple) else v
    return config_from_dict(data, base=cfg)
