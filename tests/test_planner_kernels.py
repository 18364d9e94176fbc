"""The planner's compiled kernels (numba, optional) against their NumPy code: bit-identical
distances, normals and penetrations, and the same candidates for a seed either way (epsilon, from
the nearest-facet kernel or from Qhull, to 1e-9; tests/test_planner_epsilon.py). Without
numba the comparisons are skipped; the NumPy code is still checked against the object's own
distance field."""

from __future__ import annotations

import numpy as np
import pytest

from mgg.config import Config, override
from mgg.planner import kernels
from mgg.planner.field import GridDistance, sdf_penetration

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed (the fast extra)")


@pytest.fixture(scope="module")
def mug():
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object

    return prepare_object(find_object("mug"), Config().objects)


def _points(obj, n=4000, seed=0):
    """Points near the surface, inside, and beyond the grid (where the field extrapolates)."""
    rng = np.random.default_rng(seed)
    v = np.asarray(obj.mesh.vertices)
    near = v[rng.integers(len(v), size=n)] + rng.normal(scale=0.003, size=(n, 3))
    far = rng.uniform(-0.15, 0.15, size=(n, 3))
    return np.concatenate([near, far])


def test_numpy_query_is_the_fields_own(mug):
    grid = GridDistance(mug.sdf)
    p = _points(mug)
    d, n = grid.numpy_query(p)
    d0, n0 = mug.sdf.query(p)
    assert np.allclose(d, d0, rtol=0, atol=1e-12)
    assert np.allclose(n, n0, rtol=0, atol=1e-6)
    # the distance alone (the legality tests) is the field's inside its grid; beyond it, the
    # nearest grid point's value plus the distance to it, never less than the field's
    inside = np.all((p >= grid.origin) & (p <= grid.hi), axis=1)
    assert 0 < inside.sum() < len(p)
    assert np.allclose(grid.numpy_distance(p[inside]), d0[inside], rtol=0, atol=1e-12)
    assert np.all(grid.numpy_distance(p[~inside]) >= d0[~inside] - 1e-12)


@needs_numba
def test_kernels_give_the_numpy_results_bit_for_bit(mug):
    grid = GridDistance(mug.sdf)
    p = _points(mug, seed=1)
    assert np.array_equal(kernels.grid_distance(p, grid.kernel_grid), grid.numpy_distance(p))
    d, n = kernels.grid_query(p, grid.table, grid.kernel_grid)
    d0, n0 = grid.numpy_query(p)
    assert np.array_equal(d, d0) and np.array_equal(n, n0)


def _jittered_states(name: str, obj, seed: int, scale: float):
    """A planner of ``name`` on ``obj`` and the geom poses of 64 of its start states, each
    jittered by ``scale`` of the annealer's jump (some touch, some penetrate, some miss)."""
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner

    planner = GraspPlanner(get_gripper(name), obj, Config().planner)
    rng = np.random.default_rng(seed)
    x = planner.initial_states(64, rng)
    x = np.clip(x + rng.normal(scale=scale, size=x.shape) * planner.space.bounds.jump,
                planner.space.bounds.lower, planner.space.bounds.upper)
    return planner, planner.kin.geom_T(planner.forward(planner.space.base_T(x), planner.space.driven(x)))


@needs_numba
@pytest.mark.parametrize("name", ["barrett", "franka"])
def test_penetration_kernel_is_the_numpy_test(mug, name, monkeypatch):
    planner, gT = _jittered_states(name, mug, seed=2, scale=0.05)
    bound = (planner.parts.center, planner.parts.radius)
    mask = np.arange(gT.shape[1]) % 2 == 0
    for samples in (planner.coarse, planner.samples):
        for kw in ({}, {"slack": 0.002}, {"geom_mask": mask}):
            fast = sdf_penetration(samples, gT, planner._grid, bound=bound, **kw)
            monkeypatch.setattr(kernels, "AVAILABLE", False)
            slow = sdf_penetration(samples, gT, planner._grid, bound=bound, **kw)
            monkeypatch.setattr(kernels, "AVAILABLE", True)
            assert np.array_equal(fast, slow)
            assert (fast > 0).any()
        # legality only: the kernel leaves a state at its first geom deeper than the margin
        stop = Config().planner.collision_margin
        early = sdf_penetration(samples, gT, planner._grid, bound=bound, stop=stop)
        full = sdf_penetration(samples, gT, planner._grid, bound=bound)
        assert np.array_equal((early > stop).any(axis=1), (full > stop).any(axis=1))
        assert 0 < (early > stop).any(axis=1).sum() < len(gT)


@needs_numba
def test_same_candidates_with_and_without_numba(mug, monkeypatch):
    from mgg.grippers.registry import get_gripper
    from mgg.planner.planner import GraspPlanner

    cfg = override(Config(), planner__chains=32, planner__steps=20).planner
    planner = GraspPlanner(get_gripper("barrett"), mug, cfg)
    planner.warm_up()  # compiles or loads the kernels; no random state
    a = planner.plan(12, np.random.default_rng(5))
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    b = planner.plan(12, np.random.default_rng(5))
    assert len(a) == len(b) == 12
    for k in a.arrays:
        if k != "epsilon":
            assert np.array_equal(a[k], b[k], equal_nan=True), k
    # epsilon: the nearest-facet kernel against Qhull's joggled hull, to the joggle's error
    assert np.array_equal(a["epsilon"] > 0, b["epsilon"] > 0)
    assert np.allclose(a["epsilon"], b["epsilon"], rtol=0, atol=1e-9)
    assert (a["epsilon"] > 0).any()


@needs_numba
def test_primitive_distances_are_the_primitives_own():
    from mgg.grippers.primitives import primitive_sdf

    p = np.random.default_rng(3).normal(scale=0.02, size=(5000, 3))
    for kind, size in [("sphere", [0.012, 0, 0]), ("capsule", [0.008, 0.015, 0]),
                       ("cylinder", [0.01, 0.02, 0]), ("box", [0.01, 0.02, 0.005])]:
        s = np.array(size, dtype=float)
        assert np.array_equal(kernels.primitive_sdf(kernels.PRIMITIVE_CODES[kind], s, p),
                              primitive_sdf(kind, s, p)), kind


@needs_numba
@pytest.mark.parametrize("name", ["barrett", "shadow"])
def test_exact_parts_kernel_is_the_numpy_test(mug, name, monkeypatch):
    planner, gT = _jittered_states(name, mug, seed=4, scale=0.03)
    assert planner.parts._kernel_ready(planner.samples)
    for reverse in (True, False):
        fast = planner.parts.penetration(planner.samples, gT, reverse=reverse)
        monkeypatch.setattr(kernels, "AVAILABLE", False)
        slow = planner.parts.penetration(planner.samples, gT, reverse=reverse)
        monkeypatch.setattr(kernels, "AVAILABLE", True)
        assert np.array_equal(fast, slow)
        assert (fast > 0).sum() > 10
