"""The one definition of the shard layout (schema version 3; versions 1 and 2 are still read).

A shard is one HDF5 file per (stage, gripper, object)::

    /                       attrs: schema_version, mgg_version, stage, gripper, object_id,
                                   created (ISO 8601 UTC), seed, config (TOML text), num_grasps
    /grasps/<field>         N rows each; every dataset has a ``units`` attribute
    /grasps/joint_names     (J,) names of the columns of ``joints`` and ``contact_joints``
    /grasps/joint_units     (J,) "rad" or "m" per column
    /object/<field>         the object's source, hash, scale and physical properties
    /gripper/<field>        the gripper's name, model hash, joint names, palm frame

Strings are UTF-8 variable-length strings (plain h5py: ``f["grasps/status"].asstr()[:]``;
attributes read back as ``str``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

SCHEMA_VERSION = 3
SUPPORTED_VERSIONS = (1, 2, 3)
#: fields that joined the schema after version 1 (a version 1 shard lacks them)
ADDED_IN = {"disturbance": 2, "robustness": 2}
#: version 3: shards are portable. ``object/source_file`` is the mesh's path inside its object
#: set (``object/set_name``), never an absolute path; with ``object/content_hash`` it names the
#: mesh on any machine holding the set. Paths in root attributes (``generate_shard``,
#: ``label_dir``) are relative to the run folder. Versions 1 and 2 recorded absolute paths:
#: they are read the same way, their recorded file used while it exists.
PORTABLE_SINCE = 3
STAGES = ("generate", "label", "transfer")

#: label outcome names, stored as strings in ``grasps/status``:
#: held (still grasped at the end of the test), fell (fell off or lost contact),
#: partial_contact (touched with fewer links than the gripper's threshold by the contact
#: timeout: not a grasp), no_contact (no gripper geom touched the object), penetrating (the
#: gripper started deeper than ``simulation.max_penetration`` inside the object: not
#: simulated), unstable (NaN, a MuJoCo warning or an exploding velocity)
STATUSES = ("held", "fell", "partial_contact", "no_contact", "penetrating", "unstable")


@dataclass(frozen=True)
class Field:
    """One per-grasp dataset: its dtype kind, trailing shape, units and meaning."""

    name: str
    kind: str  # "f" float64, "i" int64, "s" string, "b" bool
    shape: tuple[str, ...]  # trailing axes after N: "7", "J" (joints), "C" (contacts)
    units: str
    doc: str


POSE = Field("pose", "f", ("7",), "m, quaternion (w, x, y, z)",
             "palm frame pose in the object frame [x, y, z, qw, qx, qy, qz]")
JOINTS = Field("joints", "f", ("J",), "rad or m per joint (joint_units)",
               "joint values at the start of the grasp, columns named by joint_names")
ENERGY = Field("energy", "f", (), "1", "total contact energy (GraspIt! units: mm + weighted misalignment)")
ENERGY_DISTANCE = Field("energy_distance", "f", (), "mm", "mean contact distance term")
ENERGY_ALIGNMENT = Field("energy_alignment", "f", (), "1", "mean normal misalignment term (weighted)")
EPSILON = Field("epsilon", "f", (), "1", "Ferrari-Canny L1 force-closure quality; -1 without force closure")
CONTACT_DISTANCE = Field("contact_distance", "f", ("C",), "m",
                         "signed distance of each virtual contact to the object surface")
PREGRASP_JOINTS = Field("pregrasp_joints", "f", ("J",), "rad or m per joint (joint_units)",
                        "joint values the annealer found, before closing")
PLANNED_PENETRATION = Field("penetration", "f", (), "m",
                            "deepest penetration of the closed grasp into the object's convex parts")
FALL_TIME = Field("fall_time", "f", (), "s",
                  "object fall-off time; test time if held, -1 no contact, penetrating or unstable")
SLIP_TIME = Field("slip_time", "f", (), "s", "first time the object moved or turned past the slip limits; -1 never")
CONTACT_JOINTS = Field("contact_joints", "f", ("J",), "rad or m per joint (joint_units)",
                       "joint values when contact was reached and gravity switched on")
STATUS = Field("status", "s", (), "", "one of STATUSES: held, fell, partial_contact, no_contact, "
               "penetrating, unstable")
N_CONTACT_LINKS = Field("n_contact_links", "i", (), "1", "gripper links touching the object at release")
PENETRATION = Field("penetration", "f", (), "m", "deepest initial gripper-object penetration")
DISTURBANCE = Field("disturbance", "f", ("6",), "N",
                    "largest force on the object's centre of mass held along +x, -x, +y, -y, +z, -z "
                    "of the palm frame (ramped until slip or the cap; the force when the slide that "
                    "ended in the slip began); 0 if not held or not tested")
ROBUSTNESS = Field("robustness", "f", (), "N", "smallest of the six disturbance forces held; 0 if not held")
STEPS = Field("steps", "i", (), "1", "simulation steps the grasp's test took (every phase)")
RANK = Field("rank", "i", (), "1", "0 = longest fall time within the shard")
SOURCE_GRIPPER = Field("source_gripper", "s", (), "", "gripper the transferred grasp came from")
SOURCE_INDEX = Field("source_index", "i", (), "1", "row of the grasp in the source label shard")
SOURCE_POSE = Field("source_pose", "f", ("7",), "m, quaternion (w, x, y, z)",
                    "the source gripper's palm pose in the object frame")

#: the contact energy's named terms, each stored as ``energy_<term>`` (mgg.planner.energy
#: computes them, weighted by ``planner.weight_<term>``)
ENERGY_TERMS = (ENERGY_DISTANCE, ENERGY_ALIGNMENT)
#: the generate fields every generate and label shard has
_GENERATE = (POSE, JOINTS, ENERGY, *ENERGY_TERMS, EPSILON, CONTACT_DISTANCE)
#: the planner's candidate fields, by name: mgg.planner.candidates.Candidates, its concatenation
#: and selection, and the generate shard are all made from this declaration. The last two are
#: stored in generate shards only (a label shard's ``penetration`` is the simulation's)
CANDIDATE = _GENERATE + (PREGRASP_JOINTS, PLANNED_PENETRATION)
#: the labeller's result fields, in this order (mgg.sim.results builds its container from it)
LABEL_RESULTS = (FALL_TIME, SLIP_TIME, CONTACT_JOINTS, STATUS, N_CONTACT_LINKS, PENETRATION,
                 DISTURBANCE, ROBUSTNESS)
_LABEL_RESULTS = LABEL_RESULTS

#: fields every shard of a stage must have, in a stable order
REQUIRED: dict[str, tuple[Field, ...]] = {
    "generate": _GENERATE,
    "label": _GENERATE + _LABEL_RESULTS + (RANK,),
    "transfer": (POSE, JOINTS, SOURCE_GRIPPER, SOURCE_INDEX, SOURCE_POSE) + _LABEL_RESULTS,
}

#: units of the known entries of the object/ and gripper/ groups
OBJECT_UNITS = {
    "id": "", "name": "", "source_file": "path in the object set", "set_name": "",
    "content_hash": "sha256", "scale": "1",
    "mass": "kg", "density": "kg/m^3", "friction": "1", "com": "m", "inertia": "kg m^2",
    "volume": "m^3", "extents": "m", "num_parts": "1", "decomposition": "JSON", "repairs": "",
}
GRIPPER_UNITS = {
    "name": "", "model_hash": "sha256", "joint_names": "", "palm_pos": "m",
    "palm_quat": "quaternion (w, x, y, z)", "driven_joints": "",
}


def required(stage: str, version: int = SCHEMA_VERSION) -> tuple[Field, ...]:
    """The fields a shard of ``stage`` written with schema ``version`` must have."""
    return tuple(f for f in REQUIRED[stage] if ADDED_IN.get(f.name, 1) <= version)


def portable_path(path: str | os.PathLike, run_dir: str | os.PathLike) -> str:
    """``path`` as a shard attribute records it (version 3): relative to the run folder
    ``run_dir`` (POSIX separators), so no path of the writing machine is stored."""
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(run_dir))
    return Path(rel).as_posix()
