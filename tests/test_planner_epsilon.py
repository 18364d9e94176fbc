"""Epsilon's nearest-facet kernel (:func:`mgg.planner.kernels.hull_epsilon`) against Qhull: the
same force-closure verdicts and the same epsilon to 1e-9, on random wrench sets and on grasp-like
ones (patches of three close contacts, exactly coplanar contacts on cube faces, the friction
pyramids' coplanar edges), and batch_epsilon the same with and without the compiled kernels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from mgg.planner import kernels
from mgg.planner.quality import (
    HULL_TOL,
    NO_FORCE_CLOSURE,
    batch_epsilon,
    contact_wrenches,
    epsilon_l1,
)

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed (the fast extra)")


def _kernel_eps(w: np.ndarray) -> float:
    v, status, _ = kernels.hull_epsilon(np.ascontiguousarray(w, dtype=float), HULL_TOL)
    assert status != kernels.HULL_FAILED
    return v if status == kernels.HULL_OK and v > 1e-12 else NO_FORCE_CLOSURE


def _grasp_like(rng: np.random.Generator, n: int, cube: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contacts (B, C, 3), inward normals and touching flags of n grasps on a 3 cm sphere or
    cube: 3-6 patches of three contacts within 3 mm (as spread_contacts picks them)."""
    a, c = 0.03, 18
    pts, touch = np.zeros((n, c, 3)), np.zeros((n, c), bool)
    nrm = np.tile([0.0, 0.0, 1.0], (n, c, 1))  # the untouching ones: any unit normal
    for i in range(n):
        k = int(rng.integers(3, 7))
        for j in range(k):
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            if cube:  # a face centre's direction: contacts exactly coplanar, normals equal
                ax = int(np.argmax(np.abs(d)))
                d = np.zeros(3)
                d[ax] = np.sign(rng.normal())
            t1 = np.cross(d, [0.3, 0.5, 0.7])
            t1 /= np.linalg.norm(t1)
            t2 = np.cross(d, t1)
            centre = a * d + (0.6 * a * (rng.uniform(-1, 1, 2) @ [t1, t2]) if cube else 0)
            for m in range(3):
                off = rng.uniform(-0.003, 0.003, 2) @ [t1, t2]
                p = centre + off
                pts[i, 3 * j + m] = p if cube else a * p / np.linalg.norm(p)
                nrm[i, 3 * j + m] = -d if cube else -pts[i, 3 * j + m] / a
                touch[i, 3 * j + m] = True
    return pts, nrm, touch


@needs_numba
def test_nearest_facet_is_qhulls_on_random_sets():
    rng = np.random.default_rng(11)
    sets = []
    for i in range(150):
        w = rng.normal(size=(int(rng.integers(7, 200)), 6)) + 0.4 * rng.normal(size=6)
        if i % 5 == 0:
            w[:, 0] = np.abs(w[:, 0]) + 0.01  # all on one side of a hyperplane: no closure
        sets.append(w)
    closure = 0
    for w in sets:
        ref = epsilon_l1(w)
        got = _kernel_eps(w)
        assert (got > 0) == (ref > 0)
        assert abs(got - ref) <= 1e-9
        closure += ref > 0
    assert 50 < closure < len(sets)
    # the cross-polytope of the axes: every facet 1 / sqrt(6) from the origin
    cross = np.vstack([np.eye(6), -np.eye(6)])
    assert np.isclose(_kernel_eps(cross), 1 / np.sqrt(6), rtol=0, atol=1e-15)


@needs_numba
def test_flat_and_small_sets_have_no_closure():
    rng = np.random.default_rng(2)
    flat = rng.normal(size=(12, 6))
    flat[:, 5] = 1.0  # on an affine hyperplane that misses the origin
    through = rng.normal(size=(30, 6))
    through[:, 3] = 0.0  # in a hyperplane through the origin: not strictly inside
    for w in (np.zeros((10, 6)), rng.normal(size=(5, 6)), flat, through):
        assert _kernel_eps(w) == NO_FORCE_CLOSURE
    assert kernels.hull_epsilon(np.zeros((10, 6)), HULL_TOL)[1] == kernels.HULL_FLAT


@needs_numba
@pytest.mark.parametrize("cube", [False, True])
def test_nearest_facet_is_qhulls_on_grasp_like_sets(cube):
    rng = np.random.default_rng(3 + cube)
    pts, nrm, touch = _grasp_like(rng, 60, cube)
    closure = exact = 0
    for i in range(len(pts)):
        w = contact_wrenches(pts[i][touch[i]], nrm[i][touch[i]], np.zeros(3), 0.03)
        got = _kernel_eps(w)
        try:  # Qhull's exact hull; its merging fails on some of these (a dupridge)
            ref, tol = float((-ConvexHull(w).equations[:, -1]).min()), 1e-12
            exact += 1
        except QhullError:  # its joggled hull, off by the joggle (up to 3e-9 on the cube faces)
            ref, tol = epsilon_l1(w, joggle=True), 1e-8
        assert (got > 0) == (ref > 1e-12)
        if ref > 1e-12:
            assert abs(got - ref) <= tol
        closure += ref > 1e-12
    assert 20 < closure < len(pts) and exact > len(pts) // 2


@needs_numba
def test_batch_epsilon_with_and_without_the_kernel(monkeypatch):
    pts, nrm, touch = _grasp_like(np.random.default_rng(5), 80, False)
    touch[:3, 2:] = False  # fewer than three touching contacts: -1
    fast = batch_epsilon(pts, nrm, touch, np.zeros(3), 0.03)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    slow = batch_epsilon(pts, nrm, touch, np.zeros(3), 0.03)
    assert np.array_equal(fast > 0, slow > 0)
    assert np.allclose(fast, slow, rtol=0, atol=1e-9)
    assert np.all(fast[:3] == NO_FORCE_CLOSURE) and 5 < (fast > 0).sum() < 77
    assert np.all((fast == NO_FORCE_CLOSURE) | (fast > 0))


@needs_numba
def test_sets_the_kernel_gives_up_on_go_to_qhull(monkeypatch):
    pts, nrm, touch = _grasp_like(np.random.default_rng(6), 30, False)
    want = batch_epsilon(pts, nrm, touch, np.zeros(3), 0.03)
    real = kernels.hull_epsilons

    def every_other_fails(w, first, tol):
        val, status = real(w, first, tol)
        status[::2] = kernels.HULL_FAILED
        return val, status

    monkeypatch.setattr(kernels, "hull_epsilons", every_other_fails)
    got = batch_epsilon(pts, nrm, touch, np.zeros(3), 0.03)
    assert np.allclose(got, want, rtol=0, atol=1e-9)
    assert np.array_equal(got > 0, want > 0) and (got > 0).any()
