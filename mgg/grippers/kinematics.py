"""Batched forward kinematics in numpy, for the planner.

Reproduces MuJoCo's ``mj_kinematics`` (body frames, hinge and slide joints about their
anchors, the joint reference ``qpos0``) for B configurations and base poses at once, so the
planner can score thousands of hand states without an ``MjData`` each. The loop runs over
bodies (a few dozen), never over the batch.

Body index i in every array is MuJoCo body id i + 1 (the world body is left out, so
``body_names[0] == "base"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgg.errors import GripperSpecError
from mgg.grippers.model import Gripper, apply_couplings
from mgg.transforms import quat_to_mat

_GEOM_TYPES = {0: "plane", 1: "hfield", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder",
               6: "box", 7: "mesh", 8: "sdf"}


@dataclass(frozen=True)
class FK:
    """World poses of every body: body_T (B, nbody, 4, 4) [m]; q (B, J) the joints used."""

    body_T: np.ndarray
    q: np.ndarray


@dataclass(frozen=True)
class CollisionGeom:
    """One collision primitive: body index, MuJoCo type name, size (3,) [m], pose in the body (4, 4)."""

    body: int
    type: str
    size: np.ndarray
    T_in_body: np.ndarray
    name: str
    geom_id: int  # MuJoCo geom id

    def __iter__(self):  # unpacks as (body, type, size, T_in_body)
        return iter((self.body, self.type, self.size, self.T_in_body))


class Kinematics:
    """Batched FK of one gripper (numpy only after construction)."""

    def __init__(self, gripper: Gripper):
        import mujoco

        m = gripper.load_model()
        self.gripper = gripper
        self.joint_names: tuple[str, ...] = tuple(gripper.joint_names)
        self.driven_names: tuple[str, ...] = tuple(gripper.driven_joints)
        if any(int(m.jnt_qposadr[j]) != j for j in range(m.njnt)):
            raise GripperSpecError(f"gripper {gripper.name!r}: every joint must be a hinge or slide "
                                   f"(one qpos each)")
        self.couplings = gripper.couplings
        self.lower = np.array(m.jnt_range[:, 0], dtype=float)
        self.upper = np.array(m.jnt_range[:, 1], dtype=float)
        self._qpos0 = np.array(m.qpos0, dtype=float)
        self.body_names: tuple[str, ...] = tuple(
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody))
        self._parent = np.array(m.body_parentid[1:], dtype=int) - 1  # -1 = world
        self._body_pos = np.array(m.body_pos[1:], dtype=float)
        self._body_rot = quat_to_mat(np.array(m.body_quat[1:], dtype=float))
        # joints of each body, in MuJoCo's order: (joint index, is_hinge, local axis, local anchor)
        slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
        self._body_joints: list[list[tuple[int, bool, np.ndarray, np.ndarray]]] = []
        for b in range(1, m.nbody):
            js = []
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                js.append((j, int(m.jnt_type[j]) != slide, np.array(m.jnt_axis[j], dtype=float),
                           np.array(m.jnt_pos[j], dtype=float)))
            self._body_joints.append(js)

        self._driven_idx = np.array([self.joint_names.index(n) for n in self.driven_names], dtype=int)
        self._open = gripper.open_q()

        vcs = gripper.spec.virtual_contacts
        self._vc_body = np.array([self.body_names.index(v.body) for v in vcs], dtype=int)
        self._vc_pos = np.array([v.pos for v in vcs], dtype=float).reshape(-1, 3)
        self._vc_normal = np.array([v.normal for v in vcs], dtype=float).reshape(-1, 3)

        geoms = []
        for g in range(m.ngeom):
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue
            t = np.eye(4)
            t[:3, :3] = quat_to_mat(np.array(m.geom_quat[g], dtype=float))
            t[:3, 3] = m.geom_pos[g]
            geoms.append(CollisionGeom(body=int(m.geom_bodyid[g]) - 1, type=_GEOM_TYPES[int(m.geom_type[g])],
                                       size=np.array(m.geom_size[g], dtype=float), T_in_body=t,
                                       name=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "", geom_id=g))
        self.collision_geoms: list[CollisionGeom] = geoms
        self._geom_body = np.array([g.body for g in geoms], dtype=int)
        self._geom_local = np.array([g.T_in_body for g in geoms]).reshape(-1, 4, 4)

    # ------------------------------------------------------------------ joint vectors

    def body_index(self, name: str) -> int:
        """Index of body ``name`` in FK arrays (MuJoCo body id - 1)."""
        try:
            return self.body_names.index(name)
        except ValueError:
            from mgg.errors import suggest

            raise GripperSpecError(f"gripper {self.gripper.name!r} has no body {name!r}"
                                   f"{suggest(name, self.body_names)}") from None

    def apply_couplings(self, q: np.ndarray) -> np.ndarray:
        """q (B, J) with every coupled joint set from its equality (a copy)."""
        return apply_couplings(q, self.couplings)

    def full_from_driven(self, qd: np.ndarray) -> np.ndarray:
        """Full joint vectors (B, J) from driven values (B, D) [m or rad] in ``driven_names`` order.

        Static joints sit at their open value; coupled joints follow their equality.
        """
        qd = np.asarray(qd, dtype=float)
        q = np.broadcast_to(self._open, qd.shape[:-1] + self._open.shape).copy()
        q[..., self._driven_idx] = qd
        return self.apply_couplings(q)

    # ------------------------------------------------------------------ kinematics

    def forward(self, q: np.ndarray, T_base: np.ndarray | None = None) -> FK:
        """World poses of every body for joints q (B, J) and base poses T_base (B, 4, 4).

        T_base defaults to the identity (the base at the world origin, as in the model).
        Couplings are not applied here; pass a full, consistent q.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        B = q.shape[0]
        if q.shape[1] != len(self.joint_names):
            raise ValueError(f"q has {q.shape[1]} columns; expected {len(self.joint_names)} ({self.joint_names})")
        if T_base is None:
            T_base = np.broadcast_to(np.eye(4), (B, 4, 4))
        T_base = np.asarray(T_base, dtype=float)
        nb = len(self.body_names)
        R = np.empty((B, nb, 3, 3))
        p = np.empty((B, nb, 3))
        dq = q - self._qpos0
        for b in range(nb):
            par = self._parent[b]
            if par < 0:
                Rp, pp = T_base[:, :3, :3], T_base[:, :3, 3]
            else:
                Rp, pp = R[:, par], p[:, par]
            pb = pp + Rp @ self._body_pos[b]
            Rb = Rp @ self._body_rot[b]
            for j, hinge, axis, anchor in self._body_joints[b]:
                if hinge:
                    xanchor = pb + Rb @ anchor
                    Rb = Rb @ _axis_angle(axis, dq[:, j])
                    pb = xanchor - Rb @ anchor
                else:
                    pb = pb + (Rb @ axis) * dq[:, j, None]
            R[:, b] = Rb
            p[:, b] = pb
        T = np.zeros((B, nb, 4, 4))
        T[..., :3, :3] = R
        T[..., :3, 3] = p
        T[..., 3, 3] = 1.0
        return FK(body_T=T, q=q)

    def contacts(self, fk: FK) -> tuple[np.ndarray, np.ndarray]:
        """Virtual contacts in the world: points (B, C, 3) [m] and unit outward normals (B, C, 3)."""
        return self.contacts_of(fk.body_T)

    def contacts_of(self, body_T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`contacts` from body poses (B, nb, 4, 4) (a subset of an FK's rows, say), by
        stacked matrix products (a third of the time of an einsum; the planner's annealer asks
        for them at every evaluation)."""
        Tb = body_T[:, self._vc_body]  # (B, C, 4, 4)
        R = Tb[..., :3, :3]
        return ((R @ self._vc_pos[:, :, None])[..., 0] + Tb[..., :3, 3],
                (R @ self._vc_normal[:, :, None])[..., 0])

    def geom_T(self, fk: FK) -> np.ndarray:
        """World poses (B, G, 4, 4) of ``collision_geoms``."""
        return fk.body_T[:, self._geom_body] @ self._geom_local

    def palm_T(self, fk: FK) -> np.ndarray:
        """World pose (B, 4, 4) of the canonical palm frame."""
        return fk.body_T[:, 0] @ self.gripper.T_palm_in_base


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (B, 3, 3) about a fixed unit axis (3,) by angles (B,) [rad], via MuJoCo's quaternion."""
    half = 0.5 * angle
    s = np.sin(half)
    quat = np.stack([np.cos(half), axis[0] * s, axis[1] * s, axis[2] * s], axis=-1)
    return quat_to_mat(quat)
