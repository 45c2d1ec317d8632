"""Euclidean distance from points to the convex hull of a few vertices, degenerate hulls included.

The leaders' hull in the examples is a planar polygon (z = 2) that can collapse to a segment
(Example 1 whenever ``cos`` or ``sin`` of its angle is zero) or is a segment through the origin
(Example 2). :func:`hull_distance` finds the hull's affine dimension from the singular values of
the centred vertices and uses an exact projection in each case:

- dimension 0 (one point): the distance to it;
- dimension 1 (a segment): project on the line, clamp to the segment's ends;
- dimension 2 (a planar polygon): split into the out-of-plane offset and the in-plane distance to
  the 2-D hull (0 inside; outside, the nearest of its edges), ``d = hypot(offset, in-plane)``;
- dimension 3 (a polytope): 0 inside (all facet inequalities hold); outside, the nearest of the
  hull's edges and of the facets whose plane projection of the point falls inside the facet.

A singular value below ``rtol * max(extent, |v|_max)`` counts as zero (``extent`` the vertices'
largest distance from their centroid, ``|v|_max`` their largest coordinate, ``rtol = 1e-12`` by
default), so a hull flatter than that is treated as the lower-dimensional one; the error this
makes is of that order.
Planar hulls come from a monotone chain (a few leaders: far cheaper than Qhull), 3-D hulls from
scipy's Qhull (:class:`scipy.spatial.ConvexHull`); the distances are closed-form and vectorised
over points, edges and facets.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["hull_distance", "hull_dimension"]


def _as_rows(a, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ConfigError(f"{name}: must have shape (m, 3) with m >= 1, got {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: must be finite")
    return arr


def _frame(vertices: np.ndarray, rtol: float) -> tuple[np.ndarray, int, np.ndarray]:
    """Centroid (3,), affine dimension, orthonormal rows (3, 3) ordered by decreasing spread."""
    c = vertices.mean(axis=0)
    vc = vertices - c
    if len(vertices) == 1:
        return c, 0, np.eye(3)
    extent = float(np.sqrt((vc * vc).sum(axis=1)).max())
    tol = rtol * max(extent, float(np.abs(vertices).max()))  # the centroid itself carries rounding
    if extent <= tol:
        return c, 0, np.eye(3)
    _, s, vt = np.linalg.svd(vc, full_matrices=True)
    dim = int(np.sum(s > tol))
    return c, dim, vt


def hull_dimension(vertices, rtol: float = 1e-12) -> int:
    """Affine dimension (0..3) of the convex hull of ``vertices`` (m, 3), as :func:`hull_distance` sees it."""
    return _frame(_as_rows(vertices, "vertices"), rtol)[1]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n, e) from points p (n, d) to segments a -> b (e, d)."""
    ab = b - a  # (e, d)
    ap = p[:, None, :] - a[None, :, :]  # (n, e, d)
    den = (ab * ab).sum(axis=1)
    s = (ap * ab).sum(axis=2) / np.where(den > 0, den, 1.0)  # a zero-length segment: s = 0
    np.clip(s, 0.0, 1.0, out=s)
    r = ap - s[..., None] * ab
    return np.sqrt((r * r).sum(axis=2))


def _edges(simplices: np.ndarray) -> np.ndarray:
    """Unique undirected edges (e, 2) of triangles or segments (k, 2 or 3)."""
    k = simplices.shape[1]
    pairs = np.concatenate([simplices[:, [i, (i + 1) % k]] for i in range(k if k > 2 else 1)])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def _convex_polygon(q2: np.ndarray) -> np.ndarray:
    """Vertices (h, 2) of the 2-D convex hull of q2 (m, 2), counter-clockwise (Andrew's monotone
    chain; collinear points dropped). Cheaper than Qhull for the few leaders of a swarm."""
    pts = sorted(set(map(tuple, q2.tolist())))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _polygon_distance(p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """In-plane distances (n,) from points p2 (n, 2) to the convex hull of q2 (m, 2)."""
    poly = _convex_polygon(q2)
    a, b = poly, np.roll(poly, -1, axis=0)
    d = _segment_distance(p2, a, b).min(axis=1)
    if len(poly) < 3:  # numerically collinear: the segment distances are the answer
        return d
    ab = b - a
    ap = p2[:, None, :] - a[None]
    cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]
    inside = (cross >= 0.0).all(axis=1)
    return np.where(inside, 0.0, d)


class _TooFlat(Exception):
    """Qhull refused the vertices as not full-dimensional."""


def _polytope_distance(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distances (n,) from points p (n, 3) to a full-dimensional hull of v (m, 3)."""
    # scipy.spatial costs ~0.1 s to import: only 3-D hulls need it (every process imports this)
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(v)
    except QhullError as exc:
        raise _TooFlat from exc
    eq = hull.equations  # (f, 4), unit outward normals
    signed = p @ eq[:, :3].T + eq[:, 3]  # (n, f)
    inside = signed.max(axis=1) <= 0.0
    e = _edges(hull.simplices)
    d = _segment_distance(p, v[e[:, 0]], v[e[:, 1]]).min(axis=1)
    # facets: the projection onto the facet's plane inside the triangle -> |signed distance|
    tri = v[hull.simplices]  # (f, 3, 3)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    proj = p[:, None, :] - signed[..., None] * eq[None, :, :3]  # (n, f, 3)
    n_tri = np.cross(b - a, c - a)  # the triangle's own orientation (Qhull's order may differ)
    inside_tri = np.ones(signed.shape, dtype=bool)
    for x0, x1 in ((a, b), (b, c), (c, a)):
        cr = np.cross((x1 - x0)[None], proj - x0[None])
        inside_tri &= (cr * n_tri[None]).sum(axis=2) >= 0.0
    facet = np.where(inside_tri & (signed > 0), signed, np.inf).min(axis=1)
    return np.where(inside, 0.0, np.minimum(d, facet))


def hull_distance(points, vertices, rtol: float = 1e-12) -> np.ndarray:
    """Euclidean distance (n,) m from each of ``points`` (n, 3) to the convex hull of ``vertices``
    (m, 3) (0 inside or on it). Handles hulls that are a point, a segment, a planar polygon or a
    3-D polytope; ``rtol`` is the relative flatness below which a dimension is dropped."""
    p = _as_rows(points, "points")
    v = _as_rows(vertices, "vertices")
    if len(v) == 2:  # a segment (or a point): closed form, no factorisation
        return _segment_distance(p, v[:1], v[1:])[:, 0]
    c, dim, vt = _frame(v, rtol)
    pc, vc = p - c, v - c
    while True:
        try:
            return _distance_in_dim(p, v, pc, vc, dim, vt)
        except _TooFlat:  # flatter than Qhull accepts: within its precision of a plane
            dim -= 1


def _distance_in_dim(p, v, pc, vc, dim: int, vt: np.ndarray) -> np.ndarray:
    if dim == 3:
        return _polytope_distance(p, v)
    if dim == 0:
        return np.sqrt((pc * pc).sum(axis=1))
    if dim == 1:
        u = vt[0]
        tv = vc @ u
        a, b = tv.min() * u, tv.max() * u
        return _segment_distance(pc, a[None], b[None])[:, 0]
    basis, nrm = vt[:2], vt[2]
    return np.hypot(pc @ nrm, _polygon_distance(pc @ basis.T, vc @ basis.T))
