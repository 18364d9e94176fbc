"""The exact convex-parts test culls (geom, part) pairs, chunks and points by separation tests:
it must give exactly what testing every point against every part gives."""

from __future__ import annotations

import numpy as np

from mgg.grippers.primitives import primitive_sdf
from mgg.planner.parts import ConvexParts
from mgg.planner.samples import GripperSamples, rigid_apply
from mgg.transforms import random_rotations


def _brute_force(parts: ConvexParts, samples: GripperSamples, geom_T: np.ndarray) -> np.ndarray:
    b, g = geom_T.shape[:2]
    pen = np.zeros((b, g))
    for i in range(b):
        for k, geom in enumerate(samples.geoms):
            T = geom_T[i, k]
            pts = geom.points @ T[:3, :3].T + T[:3, 3]
            for pl in parts.part_planes:
                v = (pts @ pl[:, :3].T + pl[:, 3]).max(axis=1)
                pen[i, k] = max(pen[i, k], float(np.maximum(-v, 0.0).max()))
            loc = (parts.surface_points - T[:3, 3]) @ T[:3, :3]
            sd = primitive_sdf(geom.type, geom.size, loc)
            pen[i, k] = max(pen[i, k], float(np.maximum(-sd, 0.0).max()))
    return pen


def _u_shape():
    """A concave object: three boxes (a U) and a tetrahedron on top, as convex parts."""
    def box(lo, hi):
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return [box((-0.04, -0.01, 0.0), (-0.03, 0.01, 0.05)), box((0.03, -0.01, 0.0), (0.04, 0.01, 0.05)),
            box((-0.04, -0.01, -0.01), (0.04, 0.01, 0.0)),
            np.array([[0.0, 0.0, 0.06], [0.01, 0.0, 0.05], [0.0, 0.01, 0.05], [-0.01, -0.01, 0.05]])]


def test_culled_parts_test_equals_brute_force():
    parts = ConvexParts(_u_shape())
    samples = GripperSamples([("box", [0.01, 0.015, 0.004]), ("sphere", [0.008, 0, 0]),
                              ("capsule", [0.006, 0.012, 0]), ("cylinder", [0.007, 0.01, 0]),
                              ("ellipsoid", [0.006, 0.01, 0.008])], spacing=0.003)
    rng = np.random.default_rng(3)
    b, g = 60, len(samples)
    T = np.tile(np.eye(4), (b, g, 1, 1))
    T[:, :, :3, :3] = random_rotations(rng, b * g).reshape(b, g, 3, 3)
    T[:, :, :3, 3] = rng.uniform([-0.06, -0.03, -0.03], [0.06, 0.03, 0.08], size=(b, g, 3))
    pen = parts.penetration(samples, T)
    ref = _brute_force(parts, samples, T)
    assert (ref > 0).sum() > 20 and (ref == 0).sum() > 20  # both cases occur
    np.testing.assert_allclose(pen, ref, rtol=0, atol=1e-12)
    # a geom mask tests only those geoms
    mask = np.array([True, False, True, False, True])
    np.testing.assert_allclose(parts.penetration(samples, T, geom_mask=mask), ref * mask, atol=1e-12)


def test_many_faced_part_culled_by_its_coarse_polytope_equals_brute_force():
    """A scanned-looking part (a noisy sphere: hundreds of face planes) is culled by a few
    spread planes first; the result is still exactly the brute-force one."""
    rng = np.random.default_rng(5)
    d = rng.normal(size=(600, 3))
    pts = 0.03 * d / np.linalg.norm(d, axis=1, keepdims=True) * (1 + 0.02 * rng.normal(size=(600, 1)))
    parts = ConvexParts([pts])
    assert len(parts.part_planes[0]) > 400 and parts._coarse[0]
    samples = GripperSamples([("box", [0.01, 0.015, 0.004]), ("capsule", [0.006, 0.012, 0])], spacing=0.003)
    b, g = 80, len(samples)
    T = np.tile(np.eye(4), (b, g, 1, 1))
    T[:, :, :3, :3] = random_rotations(rng, b * g).reshape(b, g, 3, 3)
    T[:, :, :3, 3] = rng.uniform(-0.05, 0.05, size=(b, g, 3))
    pen = parts.penetration(samples, T)
    ref = _brute_force(parts, samples, T)
    assert (ref > 0).sum() > 20 and (ref == 0).sum() > 20
    np.testing.assert_allclose(pen, ref, rtol=0, atol=1e-12)


def test_rigid_apply_is_the_transform():
    rng = np.random.default_rng(0)
    R = random_rotations(rng, 5)
    t = rng.normal(size=(5, 3))
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(rigid_apply(R, t, p), np.einsum("nij,nj->ni", R, p) + t, atol=1e-15)
