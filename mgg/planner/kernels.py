"""Compiled kernels of the planner's hot loops (numba, optional), with the same results as NumPy.

The annealer tests every candidate state against the object's distance field: the gripper's
sample points are moved into the object frame and the field is interpolated at each of them
(:mod:`mgg.planner.field`). In NumPy that is a dozen passes over temporary arrays per call;
compiled, it is one pass over the points with no temporaries and with the culling (geoms far
from the object, chunks far from the surface) done point by point.

numba (the ``fast`` extra: ``pip install -e ".[fast]"``) is the field's standard just-in-time
compiler for numeric Python; it is optional. Without it, or with ``MGG_NUMBA=0`` in the
environment, :data:`AVAILABLE` is False and the callers use their NumPy code. The kernels do
the same floating-point operations in the same order as that code (no fast-math, no fused
multiply-add), so both give bit-identical results and a seed gives the same candidates with or
without numba (tests/test_planner_kernels.py). One kernel has no NumPy twin: epsilon's nearest
facet (:func:`hull_epsilon`), which replaces Qhull's whole hull where numba is installed and
agrees with it to round-off (1e-15 against the exact hull, 5e-10 against the joggled one the
NumPy path computes). Compiled code is cached on disk
(``cache=True``): the first import after an install compiles for a few seconds, later ones load.
"""

from __future__ import annotations

import os

import numpy as np

try:  # pragma: no cover - depends on the environment
    if os.environ.get("MGG_NUMBA", "1") == "0":
        raise ImportError("disabled by MGG_NUMBA=0")
    import numba
except ImportError:  # pragma: no cover - depends on the environment
    numba = None

#: whether the compiled kernels are in use
AVAILABLE = numba is not None
#: what computes the planner's distance-field tests, for benchmarks and logs
BACKEND = f"numba {numba.__version__}" if numba is not None else "numpy"


def _njit(fn):
    if numba is None:
        return fn
    return numba.njit(cache=True, fastmath=False, nogil=True)(fn)


@_njit
def _cell(x, y, z, grid):
    """The point clamped into the grid (cx, cy, cz), the flat index of its cell's first corner
    and the point's fractions (tx, ty, tz) across the cell; grid as for ``_grid_at``."""
    _, origin, hi, inv_h, shape, s0, s1 = grid
    cx = min(max(x, origin[0]), hi[0])
    cy = min(max(y, origin[1]), hi[1])
    cz = min(max(z, origin[2]), hi[2])
    ux = (cx - origin[0]) * inv_h
    uy = (cy - origin[1]) * inv_h
    uz = (cz - origin[2]) * inv_h
    ix = min(np.int64(ux), shape[0] - 2)
    iy = min(np.int64(uy), shape[1] - 2)
    iz = min(np.int64(uz), shape[2] - 2)
    return cx, cy, cz, ix * s0 + iy * s1 + iz, ux - ix, uy - iy, uz - iz


@_njit
def _grid_at(x, y, z, grid):
    """Trilinear signed distance at one point (as :class:`~mgg.planner.field.GridDistance`);
    grid: (values (M,), origin (3,), hi (3,), 1 / spacing, shape (3,), stride 0, stride 1)."""
    values, s0, s1 = grid[0], grid[5], grid[6]
    cx, cy, cz, b, tx, ty, tz = _cell(x, y, z, grid)
    v0 = values[b]
    c00 = v0 + (values[b + 1] - v0) * tz
    v1 = values[b + s1]
    c01 = v1 + (values[b + s1 + 1] - v1) * tz
    v2 = values[b + s0]
    c10 = v2 + (values[b + s0 + 1] - v2) * tz
    v3 = values[b + s0 + s1]
    c11 = v3 + (values[b + s0 + s1 + 1] - v3) * tz
    c0 = c00 + (c01 - c00) * ty
    c1 = c10 + (c11 - c10) * ty
    ox = x - cx
    oy = y - cy
    oz = z - cz
    return c0 + (c1 - c0) * tx + np.sqrt(ox * ox + oy * oy + oz * oz)


@_njit
def grid_distance(points, grid):
    """Signed distances (N,) of points (N, 3) on a voxel grid (see ``GridDistance``)."""
    n = points.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = _grid_at(points[i, 0], points[i, 1], points[i, 2], grid)
    return out


@_njit
def _geom_depth(T, k, chunks, slack, stop, grid):
    """Deepest sample of geom k (pose T) inside the field, or the first one deeper than stop."""
    _, chunk_first, chunk_count, chunk_center, chunk_radius, chunk_points, chunk_size = chunks
    deepest = 0.0
    for c in range(chunk_first[k], chunk_first[k] + chunk_count[k]):
        p = chunk_center[c]
        x = T[0, 0] * p[0] + T[0, 1] * p[1] + T[0, 2] * p[2] + T[0, 3]
        y = T[1, 0] * p[0] + T[1, 1] * p[1] + T[1, 2] * p[2] + T[1, 3]
        z = T[2, 0] * p[0] + T[2, 1] * p[1] + T[2, 2] * p[2] + T[2, 3]
        if not (_grid_at(x, y, z, grid) < chunk_radius[c] + slack):
            continue
        for j in range(chunk_size[c]):
            p = chunk_points[c, j]
            x = T[0, 0] * p[0] + T[0, 1] * p[1] + T[0, 2] * p[2] + T[0, 3]
            y = T[1, 0] * p[0] + T[1, 1] * p[1] + T[1, 2] * p[2] + T[1, 3]
            z = T[2, 0] * p[0] + T[2, 1] * p[1] + T[2, 2] * p[2] + T[2, 3]
            d = -_grid_at(x, y, z, grid)
            if d > deepest:
                deepest = d
                if deepest > stop:
                    return deepest
    return deepest


@_njit
def sample_penetration(geom_T, mask, bound, chunks, grid, pen):
    """Deepest penetration into pen (B, G) of the geoms' surface samples into the distance
    field, as :func:`~mgg.planner.field.sdf_penetration` computes it: geoms (B, G, 4, 4) whose
    bounding sphere misses the object's or that ``mask`` (G,) leaves out are skipped, and so
    are chunks whose centre is farther from the surface than their radius plus the slack.

    bound: (centre (3,), radius + slack, slack, stop): a state is left as soon as one of its
    geoms is deeper than ``stop`` (that geom gets a depth above stop, the rest of the state's
    geoms 0; ``inf``: every depth exact); chunks: (geom radius (G,), first chunk (G,), chunks
    (G,), chunk centre (K, 3), chunk radius (K,), chunk points (K, P, 3), points (K,));
    grid: as for ``_grid_at``."""
    bound_center, bound_radius, slack, stop = bound
    geom_radius = chunks[0]
    nb, ng = pen.shape
    for b in range(nb):
        for k in range(ng):
            if not mask[k]:
                continue
            T = geom_T[b, k]
            dx = T[0, 3] - bound_center[0]
            dy = T[1, 3] - bound_center[1]
            dz = T[2, 3] - bound_center[2]
            r = geom_radius[k] + bound_radius
            if dx * dx + dy * dy + dz * dz > r * r:
                continue
            deepest = _geom_depth(T, k, chunks, slack, stop, grid)
            if deepest > pen[b, k]:
                pen[b, k] = deepest
            if deepest > stop:
                break


@_njit
def _gradient(v, sx, sy, sz, tx, ty, tz):
    """The gradient (3 floats) of the trilinear interpolation of corner values v (8,)."""
    gx = ((v[4] - v[0]) * sy * sz + (v[5] - v[1]) * sy * tz
          + (v[6] - v[2]) * ty * sz + (v[7] - v[3]) * ty * tz)
    gy = ((v[2] - v[0]) * sx * sz + (v[3] - v[1]) * sx * tz
          + (v[6] - v[4]) * tx * sz + (v[7] - v[5]) * tx * tz)
    gz = ((v[1] - v[0]) * sx * sy + (v[3] - v[2]) * sx * ty
          + (v[5] - v[4]) * tx * sy + (v[7] - v[6]) * tx * ty)
    return gx, gy, gz


@_njit
def _query_at(x, y, z, table, grid, offs, w, v):
    """Distance and normal (4 floats, the normal not yet unit) at one point; offs (8,): the
    corners' offsets; w, v (8,): scratch."""
    cx, cy, cz, b, tx, ty, tz = _cell(x, y, z, grid)
    sx, sy, sz = 1.0 - tx, 1.0 - ty, 1.0 - tz
    a_, b_, c_, d_ = sx * sy, sx * ty, tx * sy, tx * ty
    w[0], w[1], w[2], w[3] = a_ * sz, a_ * tz, b_ * sz, b_ * tz
    w[4], w[5], w[6], w[7] = c_ * sz, c_ * tz, d_ * sz, d_ * tz
    r = table[b + offs[0]]
    sd, nx, ny, nz = w[0] * r[0], w[0] * r[1], w[0] * r[2], w[0] * r[3]
    v[0] = r[0]
    for k in range(1, 8):
        r = table[b + offs[k]]
        sd = sd + w[k] * r[0]
        nx = nx + w[k] * r[1]
        ny = ny + w[k] * r[2]
        nz = nz + w[k] * r[3]
        v[k] = r[0]
    gx, gy, gz = _gradient(v, sx, sy, sz, tx, ty, tz)
    nlen = np.sqrt(nx * nx + ny * ny + nz * nz)
    glen = np.sqrt(gx * gx + gy * gy + gz * gz)
    if ((nlen < 0.9) or (nx * gx + ny * gy + nz * gz < 0.5 * nlen * glen)) and (glen > 0):
        nx, ny, nz = gx, gy, gz
    ox, oy, oz = x - cx, y - cy, z - cz
    dout = np.sqrt(ox * ox + oy * oy + oz * oz)
    if dout > 0:
        m = max(np.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
        vx = x - (cx - sd * (nx / m))
        vy = y - (cy - sd * (ny / m))
        vz = z - (cz - sd * (nz / m))
        sd = np.sign(sd) * min(np.sqrt(vx * vx + vy * vy + vz * vz), abs(sd) + dout)
        nx, ny, nz = vx, vy, vz
    return sd, nx, ny, nz


@_njit
def grid_query(points, table, grid):
    """Signed distances (N,) and unit outward normals (N, 3) of points (N, 3) on a voxel grid
    with rows (distance, normal) per node, table (M, 4) (see ``GridDistance.query``)."""
    s0, s1 = grid[5], grid[6]
    n = points.shape[0]
    sd_out = np.empty(n)
    n_out = np.empty((n, 3))
    offs = np.array([0, 1, s1, s1 + 1, s0, s0 + 1, s0 + s1, s0 + s1 + 1])
    w = np.empty(8)
    v = np.empty(8)
    for i in range(n):
        sd, nx, ny, nz = _query_at(points[i, 0], points[i, 1], points[i, 2], table, grid, offs, w, v)
        m = max(np.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
        sd_out[i] = sd
        n_out[i, 0] = nx / m
        n_out[i, 1] = ny / m
        n_out[i, 2] = nz / m
    return sd_out, n_out


# ------------------------------------------------------------------ the exact test (convex parts)

#: primitive type codes of the kernels (other types: the NumPy code)
PRIMITIVE_CODES = {"sphere": 0, "capsule": 1, "cylinder": 2, "box": 3}


@_njit
def _primitive_sdf(code, size, x, y, z):
    """Signed distance of a point in a primitive's frame (as :mod:`mgg.grippers.primitives`)."""
    if code == 0:
        return np.sqrt(x * x + y * y + z * z) - size[0]
    if code == 1:
        h = size[1]
        dz = z - min(max(z, -h), h)
        return np.sqrt(x * x + y * y + dz * dz) - size[0]
    if code == 2:
        d0 = np.hypot(x, y) - size[0]
        d1 = abs(z) - size[1]
        return min(max(d0, d1), 0.0) + np.hypot(max(d0, 0.0), max(d1, 0.0))
    qx, qy, qz = abs(x) - size[0], abs(y) - size[1], abs(z) - size[2]
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return np.sqrt(ox * ox + oy * oy + oz * oz) + min(max(max(qx, qy), qz), 0.0)


@_njit
def primitive_sdf(code, size, points):
    """Signed distances (N,) of points (N, 3) in a primitive's frame (for tests)."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = _primitive_sdf(code, size, points[i, 0], points[i, 1], points[i, 2])
    return out


@_njit
def _plane_max(planes, nf, x, y, z, stop):
    """max_f (n_f . p + c_f) over the first nf planes (F, 4), or the first value above stop."""
    best = -np.inf
    for f in range(nf):
        v = x * planes[f, 0] + y * planes[f, 1] + z * planes[f, 2] + planes[f, 3]
        if v > best:
            best = v
            if best > stop:
                return best
    return best


@_njit
def _forward_pair(T, parts_list, chunks, parts, cull, grid):
    """Deepest gripper sample of one geom (pose T) inside the parts of parts_list."""
    _, _, _, chunk_center, chunk_radius, chunk_points, chunk_size = chunks
    lo, hi, planes, n_planes = parts
    first, count, excess, tol = cull
    deepest = 0.0
    for c in range(first, first + count):
        p = chunk_center[c]
        x = T[0, 0] * p[0] + T[0, 1] * p[1] + T[0, 2] * p[2] + T[0, 3]
        y = T[1, 0] * p[0] + T[1, 1] * p[1] + T[1, 2] * p[2] + T[1, 3]
        z = T[2, 0] * p[0] + T[2, 1] * p[1] + T[2, 2] * p[2] + T[2, 3]
        r = chunk_radius[c]
        if not (_grid_at(x, y, z, grid) < r + excess):
            continue
        r = r + tol
        for k in parts_list:
            if (x < lo[k, 0] - r or y < lo[k, 1] - r or z < lo[k, 2] - r
                    or x > hi[k, 0] + r or y > hi[k, 1] + r or z > hi[k, 2] + r):
                continue
            if _plane_max(planes[k], n_planes[k], x, y, z, r) > r:
                continue
            for j in range(chunk_size[c]):
                q = chunk_points[c, j]
                px = T[0, 0] * q[0] + T[0, 1] * q[1] + T[0, 2] * q[2] + T[0, 3]
                py = T[1, 0] * q[0] + T[1, 1] * q[1] + T[1, 2] * q[2] + T[1, 3]
                pz = T[2, 0] * q[0] + T[2, 1] * q[1] + T[2, 2] * q[2] + T[2, 3]
                if (px < lo[k, 0] or py < lo[k, 1] or pz < lo[k, 2]
                        or px > hi[k, 0] or py > hi[k, 1] or pz > hi[k, 2]):
                    continue
                d = -_plane_max(planes[k], n_planes[k], px, py, pz, 0.0)
                if d > deepest:
                    deepest = d
    return deepest


@_njit
def _reverse_pair(T, code, size, reach_geom, surface, tol):
    """Deepest part surface point inside one geom (pose T, primitive code and size)."""
    s_center, s_radius, s_points, s_count = surface
    tx, ty, tz = T[0, 3], T[1, 3], T[2, 3]
    deepest = 0.0
    for c in range(s_center.shape[0]):
        dx = s_center[c, 0] - tx
        dy = s_center[c, 1] - ty
        dz = s_center[c, 2] - tz
        reach = reach_geom + s_radius[c] + tol
        if dx * dx + dy * dy + dz * dz > reach * reach:
            continue
        lx = T[0, 0] * dx + T[1, 0] * dy + T[2, 0] * dz
        ly = T[0, 1] * dx + T[1, 1] * dy + T[2, 1] * dz
        lz = T[0, 2] * dx + T[1, 2] * dy + T[2, 2] * dz
        if not (_primitive_sdf(code, size, lx, ly, lz) <= s_radius[c] + tol):
            continue
        for j in range(s_count[c]):
            q = s_points[c, j]
            dx, dy, dz = q[0] - tx, q[1] - ty, q[2] - tz
            lx = T[0, 0] * dx + T[1, 0] * dy + T[2, 0] * dz
            ly = T[0, 1] * dx + T[1, 1] * dy + T[2, 1] * dz
            lz = T[0, 2] * dx + T[1, 2] * dy + T[2, 2] * dz
            d = -_primitive_sdf(code, size, lx, ly, lz)
            if d > deepest:
                deepest = d
    return deepest


@_njit
def parts_penetration(pairs, geoms, chunks, parts, surface, cull, grid, pen):
    """The exact test of :meth:`~mgg.planner.parts.ConvexParts.penetration` for (state, geom)
    pairs: (poses T (N, 4, 4), state rows (N,), geoms ks (N,), and the parts each may meet:
    first (N,), count (N,) into part indices (M,)): the gripper's samples inside the parts
    (forward) and, where ``surface`` has chunks, the parts' surface points inside the geoms
    (reverse), into pen (B, G). geoms: (type code (G,), size (G, 3)); chunks: the gripper's chunks (as for
    :func:`sample_penetration`); parts: (box lo (K, 3), box hi (K, 3), planes (K, F, 4),
    planes per part (K,)); surface: (chunk centre (Q, 3), radius (Q,), points (Q, P, 3),
    points per chunk (Q,)); cull: (the parts' excess over the field, round-off slack)."""
    T, rows, ks, pair_first, pair_count, pair_part = pairs
    codes, sizes = geoms
    geom_radius, geom_first, geom_count = chunks[0], chunks[1], chunks[2]
    excess, tol = cull
    for i in range(T.shape[0]):
        k = ks[i]
        plist = pair_part[pair_first[i]: pair_first[i] + pair_count[i]]
        d = _forward_pair(T[i], plist, chunks, parts, (geom_first[k], geom_count[k], excess, tol), grid)
        if surface[0].shape[0] > 0:
            d = max(d, _reverse_pair(T[i], codes[k], sizes[k], geom_radius[k], surface, tol))
        if d > pen[rows[i], k]:
            pen[rows[i], k] = d


# ---------------------------------------------------------------- epsilon: the nearest facet

#: statuses of :func:`hull_epsilon`: the value is the hull's nearest facet offset; the wrenches
#: do not affinely span the wrench space (no force closure); round-off made the expansion
#: inconsistent (the caller computes that set's hull with Qhull instead)
HULL_OK, HULL_FLAT, HULL_FAILED = 0, 1, 2


@_njit
def _dot(x, y):
    """x . y of two vectors (a loop: no temporary)."""
    d = 0.0
    for j in range(x.shape[0]):
        d += x[j] * y[j]
    return d


@_njit
def _pivot(D, r, used):
    """Row and column of the largest |D[i, j]| over rows i >= r and unused columns j, and it."""
    best, bi, bj = -1.0, r, 0
    for i in range(r, D.shape[0]):
        for j in range(D.shape[1]):
            if not used[j] and abs(D[i, j]) > best:
                best, bi, bj = abs(D[i, j]), i, j
    return bi, bj, best


@_njit
def _null_vector(D, a, tol_piv):
    """A null vector of D (5, 6) (overwritten) into a (6,), not normalised, by Gauss-Jordan
    elimination with full pivoting; False where a pivot is below tol_piv (rank below 5)."""
    used = np.zeros(6, dtype=np.bool_)
    col = np.empty(5, dtype=np.int64)
    for r in range(5):
        bi, bj, best = _pivot(D, r, used)
        if not (best > tol_piv):
            return False
        for j in range(6):
            D[r, j], D[bi, j] = D[bi, j], D[r, j]
        used[bj] = True
        col[r] = bj
        inv = 1.0 / D[r, bj]
        for j in range(6):
            D[r, j] *= inv
        for i in range(5):
            f = D[i, bj]
            if i != r and f != 0.0:
                for j in range(6):
                    D[i, j] -= f * D[r, j]
    free = 0
    for j in range(6):
        a[j] = 0.0
        if not used[j]:
            free = j
    a[free] = 1.0
    for r in range(5):
        a[col[r]] = -D[r, free]
    return True


@_njit
def _facet_plane(W, vs, c, a, tol_piv):
    """The hyperplane through the six wrenches W[vs] (vs (6,)): its unit normal into a (6,)
    and (offset, largest distance of the six from it, distance of c inside it, ok), oriented so
    that the point c lies on its inner side (a . c < offset); ok is False where the six points
    are affinely dependent (a pivot below tol_piv)."""
    D = np.empty((5, 6))
    for i in range(5):
        for j in range(6):
            D[i, j] = W[vs[i + 1], j] - W[vs[0], j]
    if not _null_vector(D, a, tol_piv):
        return 0.0, 0.0, 0.0, False
    a /= np.sqrt(_dot(a, a))
    d = np.empty(6)
    for i in range(6):
        d[i] = _dot(a, W[vs[i]])
    b = np.sum(d) / 6.0
    res = np.max(np.abs(d - b))
    ac = _dot(a, c)
    if ac > b:
        a *= -1.0
        b, ac = -b, -ac
    return b, res, b - ac, True


@_njit
def _grow(x, n):
    y = np.zeros((n,) + x.shape[1:], dtype=x.dtype)
    y[: x.shape[0]] = x
    return y


@_njit
def _start_simplex(W, scale, simplex):
    """Seven wrenches of W (M, 6) spanning a simplex into simplex (7,): the farthest from the
    mean, then each time the one farthest from the affine hull of those picked. False if some
    step finds none farther than 1e-9 of the scale (W lies in a hyperplane)."""
    R = W - W.sum(axis=0) / W.shape[0]
    simplex[0] = np.argmax(np.sum(R * R, axis=1))
    R = W - W[simplex[0]]
    for k in range(1, 7):
        d2 = np.sum(R * R, axis=1)
        i = np.argmax(d2)
        if not (np.sqrt(d2[i]) > 1e-9 * scale):
            return False
        simplex[k] = i
        u = R[i] / np.sqrt(d2[i])
        R -= np.outer(R @ u, u)
    return True


@_njit
def _new_hull(W, simplex, c, cap, tol_piv, atol):
    """The facets of the start simplex: (verts (cap, 6), nb (cap, 6), A (cap, 6), B (cap,),
    alive (cap,), stamp (cap,)), and whether each facet's plane is sound."""
    hull = (np.full((cap, 6), -1, dtype=np.int64), np.full((cap, 6), -1, dtype=np.int64),
            np.zeros((cap, 6)), np.zeros(cap), np.zeros(cap, dtype=np.int64),
            np.zeros(cap, dtype=np.int64))
    verts, nb, A, B, alive, _ = hull
    for f in range(7):
        n = 0
        for k in range(7):
            if k != f:
                verts[f, n] = simplex[k]
                nb[f, n] = k  # the facet without simplex[k] shares the ridge without it
                n += 1
        b, res, inner, ok = _facet_plane(W, verts[f], c, A[f], tol_piv)
        if not ok or res > atol or inner <= atol:
            return hull, False
        B[f] = b
        alive[f] = 1
    return hull, True


@_njit
def _visible(W, p, f, it, hull, stack, vis, atol):
    """The facets that see W[p] (more than atol beyond their plane), connected to facet f:
    into vis, stamped +it (the neighbours tested and not seeing it -it); how many."""
    _, nb, A, B, _, stamp = hull
    ns, nvis = 1, 0
    stack[0] = f
    stamp[f] = it
    while ns > 0:
        ns -= 1
        g = stack[ns]
        vis[nvis] = g
        nvis += 1
        for k in range(6):
            h = nb[g, k]
            if stamp[h] == it or stamp[h] == -it:
                continue
            if _dot(A[h], W[p]) - B[h] > atol:
                stamp[h] = it
                stack[ns] = h
                ns += 1
            else:
                stamp[h] = -it
    return nvis


@_njit
def _horizon(vis, nvis, it, hull, hor):
    """The ridges between the visible facets and the rest: (visible facet, its vertex
    position opposite the ridge, the facet beyond, that facet's position pointing back) into
    hor's first four arrays; how many, or -1 where the adjacency is inconsistent."""
    _, nb, _, _, _, stamp = hull
    hg, hk, hh, hm = hor[0], hor[1], hor[2], hor[3]
    nh = 0
    for t in range(nvis):
        g = vis[t]
        for k in range(6):
            h = nb[g, k]
            if stamp[h] == it:
                continue
            hg[nh], hk[nh], hh[nh], hm[nh] = g, k, h, -1
            for n in range(6):
                if nb[h, n] == g:
                    hm[nh] = n
            if hm[nh] < 0:
                return -1
            nh += 1
    return nh


@_njit
def _cone(W, p, c, nh, hull, hor, tol_piv, atol):
    """The new facets: each horizon ridge with W[p], their planes into hor; False if one is
    degenerate (its six points affinely dependent, off its plane, or c not inside it)."""
    verts = hull[0]
    hg, hk, nv, na, nbv = hor[0], hor[1], hor[4], hor[5], hor[6]
    for t in range(nh):
        nv[t] = verts[hg[t]]
        nv[t, hk[t]] = p
        b, res, inner, ok = _facet_plane(W, nv[t], c, na[t], tol_piv)
        if not ok or res > atol or inner <= atol:
            return False
        nbv[t] = b
    return True


@_njit
def _replace(vis, nvis, nh, hull, hor, free, nfree, top):
    """The visible facets' slots freed, the new facets written into free slots (then past
    top), linked across the horizon; returns (free count, top)."""
    verts, nb, A, B, alive, stamp = hull
    hk, hh, hm, nv, na, nbv, slots = hor[1], hor[2], hor[3], hor[4], hor[5], hor[6], hor[7]
    for t in range(nvis):
        alive[vis[t]] = 0
        free[nfree] = vis[t]
        nfree += 1
    for t in range(nh):
        if nfree > 0:
            nfree -= 1
            s = free[nfree]
        else:
            s = top
            top += 1
        slots[t] = s
        verts[s], A[s], B[s], alive[s], stamp[s] = nv[t], na[t], nbv[t], 1, 0
        nb[s] = -1
        nb[s, hk[t]] = hh[t]
        nb[hh[t], hm[t]] = s
    return nfree, top


@_njit
def _link(nh, m, hull, hor):
    """Neighbours among the new facets: the two sharing each 4-face of the horizon (with the
    new wrench, a ridge of both); False unless every 4-face is in exactly two."""
    nb = hull[1]
    hk, nv, slots, keys, who = hor[1], hor[4], hor[7], hor[8], hor[9]
    q = np.empty(4, dtype=np.int64)
    e = 0
    for t in range(nh):
        for jj in range(6):
            if jj == hk[t]:
                continue
            n4 = 0
            for n in range(6):
                if n != hk[t] and n != jj:
                    q[n4] = nv[t, n]
                    n4 += 1
            q.sort()
            keys[e] = ((q[0] * m + q[1]) * m + q[2]) * m + q[3]
            who[e] = t * 6 + jj
            e += 1
    order = np.argsort(keys[:e])
    for i in range(0, e, 2):
        k0 = keys[order[i]]
        if i + 1 >= e or keys[order[i + 1]] != k0 or (i + 2 < e and keys[order[i + 2]] == k0):
            return False
        t1, j1 = divmod(who[order[i]], 6)
        t2, j2 = divmod(who[order[i + 1]], 6)
        nb[slots[t1], j1] = slots[t2]
        nb[slots[t2], j2] = slots[t1]
    return True


@_njit
def _room(hull, hor, free, stack, vis, need_facets, need_ridges):
    """hull, free, stack and vis with room for need_facets facets, hor for need_ridges ridges."""
    if need_facets > hull[0].shape[0]:
        n = max(need_facets, 2 * hull[0].shape[0])
        hull = (_grow(hull[0], n), _grow(hull[1], n), _grow(hull[2], n), _grow(hull[3], n),
                _grow(hull[4], n), _grow(hull[5], n))
        free, stack, vis = _grow(free, n), _grow(stack, n), _grow(vis, n)
    if need_ridges > hor[0].shape[0]:
        n = max(need_ridges, 2 * hor[0].shape[0])
        hor = (_grow(hor[0], n), _grow(hor[1], n), _grow(hor[2], n), _grow(hor[3], n),
               _grow(hor[4], n), _grow(hor[5], n), _grow(hor[6], n), _grow(hor[7], n),
               _grow(hor[8], 5 * n), _grow(hor[9], 5 * n))
    return hull, hor, free, stack, vis


@_njit
def hull_epsilon(W, tol):
    """The offset of the facet of the convex hull of wrenches W (M, 6) nearest the origin
    (the Ferrari-Canny epsilon where positive), by expanding a polytope inside the hull towards
    the origin's nearest facet (the expanding-polytope algorithm of collision detection).

    Starting from a simplex of seven wrenches, the facet nearest the origin is taken; the
    wrench farthest beyond its plane is added (the facets it sees are replaced by its cone over
    their horizon), until no wrench is more than ``tol`` (relative to the largest coordinate)
    beyond the nearest facet. That facet is then a facet of the whole hull, and no facet of the
    hull is nearer: the surface built (a closed simplicial surface around an interior point,
    whose facet planes all keep the origin on their inner side once the offsets are positive)
    encloses the ball of that radius. Only the facets near the origin's are built, not the
    whole hull (a fraction of the facets Qhull makes).

    Returns (offset, status, wrenches added): offset <= tol means that the origin is not
    strictly inside; status HULL_OK, HULL_FLAT (W does not span R^6) or HULL_FAILED (round-off:
    a degenerate facet or an inconsistent horizon; use Qhull)."""
    m = W.shape[0]
    scale = np.max(np.abs(W)) if m else 0.0
    simplex = np.empty(7, dtype=np.int64)
    if m < 7 or scale == 0.0 or not _start_simplex(W, scale, simplex):
        return 0.0, HULL_FLAT, 0
    atol, tol_piv = tol * scale, 1e-12 * scale
    c = W[simplex].sum(axis=0) / 7.0  # the interior point that orients every facet
    cap = 256
    hull, ok = _new_hull(W, simplex, c, cap, tol_piv, atol)
    if not ok:
        return 0.0, HULL_FAILED, 0
    hor = (np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
           np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
           np.empty((cap, 6), dtype=np.int64), np.empty((cap, 6)), np.empty(cap),
           np.empty(cap, dtype=np.int64), np.empty(5 * cap, dtype=np.int64),
           np.empty(5 * cap, dtype=np.int64))
    free, stack, vis = (np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
                        np.empty(cap, dtype=np.int64))
    is_vertex = np.zeros(m, dtype=np.bool_)
    is_vertex[simplex] = True
    nfree, top, it = 0, 7, 0
    while True:
        it += 1
        B, alive = hull[3], hull[4]
        f = np.argmin(np.where(alive[:top] == 1, B[:top], np.inf))
        h = W @ hull[2][f]
        p = np.argmax(h)
        if h[p] - B[f] <= atol:
            return B[f], HULL_OK, it - 1
        if is_vertex[p]:
            return B[f], HULL_FAILED, it - 1
        nvis = _visible(W, p, f, it, hull, stack, vis, atol)
        hull, hor, free, stack, vis = _room(hull, hor, free, stack, vis, top + 6 * nvis, 6 * nvis)
        nh = _horizon(vis, nvis, it, hull, hor)
        if nh < 0 or not _cone(W, p, c, nh, hull, hor, tol_piv, atol):
            return B[f], HULL_FAILED, it - 1
        nfree, top = _replace(vis, nvis, nh, hull, hor, free, nfree, top)
        if not _link(nh, m, hull, hor):
            return hull[3][f], HULL_FAILED, it - 1
        is_vertex[p] = True


@_njit
def hull_epsilons(W, first, tol):
    """:func:`hull_epsilon` of many wrench sets: rows first[k]:first[k + 1] of W (N, 6).
    Returns offsets (K,) and statuses (K,)."""
    k = first.shape[0] - 1
    out = np.zeros(k)
    status = np.zeros(k, dtype=np.int64)
    for i in range(k):
        v, s, _ = hull_epsilon(W[first[i]: first[i + 1]], tol)
        out[i] = v
        status[i] = s
    return out, status
