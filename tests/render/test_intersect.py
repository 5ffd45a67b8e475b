"""Ray intersection: expectations built independently of the code under test.

Targets are constructed first (a point on the shape, then an origin a known distance away along a
chosen direction), exact sphere roots come from the decimal module at 60 digits, and triangle hits
from solving the 3x3 system ``o + t d = v0 + b1 e1 + b2 e2`` with ``numpy.linalg.solve``.
"""

from __future__ import annotations

import decimal
import tracemalloc

import numpy as np
import pytest

from lightlab.render.intersect import (
    EDGE_TOLERANCE,
    intersect_disk,
    intersect_plane,
    intersect_rectangle,
    intersect_sphere,
    intersect_triangles,
)

pytestmark = pytest.mark.filterwarnings("error")  # any numpy warning fails the test

REL = 1e-12  # relative tolerance on distances for well-conditioned hits
BARY = 1e-9  # absolute tolerance on barycentric / local coordinates
OUTSIDE = 1e-6  # relative margin by which "just outside" targets miss the boundary


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation (columns: right-handed orthonormal frame)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_perpendicular_unit(rng: np.random.Generator, n: np.ndarray, count: int) -> np.ndarray:
    """Unit vectors perpendicular to the unit vector n."""
    v = rng.normal(size=(count, 3))
    v -= (v @ n)[:, None] * n
    return unit(v)


def exact_sphere_t(o, d, c, r) -> list[float]:
    """Nearest positive root of |o + t d - c|^2 = r^2 in 60-digit decimal arithmetic (inf: none)."""
    ctx = decimal.Context(prec=60)
    D = decimal.Decimal
    out = []
    for oi, di in zip(np.atleast_2d(o), np.atleast_2d(d)):
        f = [ctx.subtract(D(float(a)), D(float(b))) for a, b in zip(oi, c)]
        dd = [D(float(x)) for x in di]
        a = sum((ctx.multiply(x, x) for x in dd), D(0))
        b = sum((ctx.multiply(x, y) for x, y in zip(f, dd)), D(0))
        cc = sum((ctx.multiply(x, x) for x in f), D(0)) - ctx.multiply(D(float(r)), D(float(r)))
        disc = ctx.subtract(ctx.multiply(b, b), ctx.multiply(a, cc))
        if disc < 0:
            out.append(float("inf"))
            continue
        s = ctx.sqrt(disc)
        roots = sorted([ctx.divide(-b - s, a), ctx.divide(-b + s, a)])
        positive = [x for x in roots if x > 0]
        out.append(float(positive[0]) if positive else float("inf"))
    return out


class TestIntersectSphere:
    def test_ray_towards_centre_hits_at_distance_minus_radius(self):
        rng = np.random.default_rng(1)
        n = 200
        centre = rng.uniform(-5, 5, size=3)
        radius = 1.3
        D = rng.uniform(2.0, 100.0, size=n)
        d = unit(rng.normal(size=(n, 3)))
        o = centre - D[:, None] * d
        np.testing.assert_allclose(intersect_sphere(o, d, centre, radius), D - radius, rtol=REL)

    def test_random_rays_match_exact_roots(self):
        rng = np.random.default_rng(2)
        n = 100
        centre = np.array([0.3, -0.2, 0.5])
        radius = 0.8
        o = rng.uniform(-4, 4, size=(n, 3))
        target = centre + rng.uniform(-1, 1, size=(n, 3))
        d = unit(target - o)
        t = intersect_sphere(o, d, centre, radius)
        expected = np.array(exact_sphere_t(o, d, centre, radius))
        assert np.isfinite(expected).sum() > 30 and np.isinf(expected).sum() > 5
        np.testing.assert_array_equal(np.isinf(t), np.isinf(expected))
        hit = np.isfinite(expected)
        np.testing.assert_allclose(t[hit], expected[hit], rtol=1e-13)

    def test_tangent_ray_hits_once_and_a_slightly_wider_one_misses(self):
        # Ray along +z from the origin; the sphere's centre is offset by h in y at distance 10.
        r = 0.75
        d = np.array([0.0, 0.0, 1.0])
        o = np.zeros(3)
        assert float(intersect_sphere(o, d, [0.0, r, 10.0], r)) == 10.0  # touches at (0, 0, 10)
        assert np.isinf(intersect_sphere(o, d, [0.0, r * (1 + 1e-9), 10.0], r))
        h = r * (1 - 1e-6)
        t = float(intersect_sphere(o, d, [0.0, h, 10.0], r))
        assert t == pytest.approx(10.0 - np.sqrt(r * r - h * h), rel=REL)

    def test_near_tangent_rays_in_random_orientation(self):
        rng = np.random.default_rng(3)
        n = 100
        centre = np.array([1.0, 2.0, 3.0])
        r = 0.5
        d = unit(rng.normal(size=(n, 3)))
        perp = np.cross(d, unit(rng.normal(size=(n, 3))))
        perp = unit(perp)
        D = rng.uniform(1.0, 20.0, size=n)
        for factor, hits in ((1 - 1e-6, True), (1 + 1e-6, False)):
            h = r * factor
            o = centre - D[:, None] * d + h * perp  # closest approach h at distance D
            t = intersect_sphere(o, d, centre, r)
            if hits:
                np.testing.assert_allclose(t, D - np.sqrt(r * r - h * h), rtol=1e-9)
            else:
                assert np.isinf(t).all()

    def test_origin_inside_returns_the_far_root(self):
        rng = np.random.default_rng(4)
        n = 100
        centre = np.array([0.0, 1.0, -2.0])
        r = 2.0
        o = centre + rng.uniform(-1.1, 1.1, size=(n, 3))
        d = unit(rng.normal(size=(n, 3)))
        t = intersect_sphere(o, d, centre, r)
        assert (t > 0).all()
        np.testing.assert_allclose(np.linalg.norm(o + t[:, None] * d - centre, axis=1), r, rtol=REL)
        np.testing.assert_allclose(t, exact_sphere_t(o, d, centre, r), rtol=1e-13)

    def test_distant_small_sphere_is_hit_accurately_where_the_naive_formula_fails(self):
        # Haines et al. 2019: a unit sphere at 1e8 m. The exact root (decimal, from the float64
        # inputs) differs from D by about -sqrt(1 - h^2); the robust form gets t within a few ulp
        # of t (ulp(1e8) = 1.5e-8 m), the textbook b^2 - c form is off by O(0.1) m or misses.
        rng = np.random.default_rng(5)
        n = 60
        D = 1e8
        w = unit(rng.normal(size=3))
        centre = D * w
        offsets = rng.uniform(0.0, 0.9, size=n)[:, None] * random_perpendicular_unit(rng, w, n)
        o = rng.uniform(-1, 1, size=(n, 3))
        d = unit(centre + offsets - o)
        t = intersect_sphere(o, d, centre, 1.0)
        expected = np.array(exact_sphere_t(o, d, centre, 1.0))
        assert np.isfinite(expected).all()
        assert (np.abs(t - expected) <= 8 * np.spacing(expected)).all()
        # t - D to ~1e-7 m absolute (the resolution of float64 at 1e8).
        assert np.max(np.abs((t - D) - (expected - D))) < 1.5e-7

        f = o - centre
        b = np.sum(f * d, axis=1)
        c = np.sum(f * f, axis=1) - 1.0
        with np.errstate(invalid="ignore"):
            t_naive = -b - np.sqrt(b * b - c)
        naive_error = np.where(np.isnan(t_naive), np.inf, np.abs(t_naive - expected))
        assert np.max(naive_error) > 1e-2  # the test can tell the two formulas apart

    def test_ray_leaving_the_surface_does_not_self_hit_with_t_min(self):
        rng = np.random.default_rng(6)
        n = 200
        centre = np.array([0.5, 0.5, 0.5])
        r = 1.7
        normal = unit(rng.normal(size=(n, 3)))
        p = centre + r * normal
        d = unit(rng.normal(size=(n, 3)))
        cos = np.sum(d * normal, axis=1)
        keep = np.abs(cos) > 0.1
        p, d, cos = p[keep], d[keep], cos[keep]
        t = intersect_sphere(p, d, centre, r, t_min=1e-9 * r)
        outward = cos > 0
        assert np.isinf(t[outward]).all()
        np.testing.assert_allclose(t[~outward], -2 * r * cos[~outward], rtol=1e-9)  # chord

    def test_sphere_behind_misses(self):
        t = intersect_sphere([0.0, 0.0, 5.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 1.0)
        assert np.isinf(t)

    def test_t_min_per_ray(self):
        o = np.array([[0.0, 0.0, -5.0]] * 3)
        t = intersect_sphere(o, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 1.0, t_min=np.array([0.0, 4.5, 6.5]))
        assert t.tolist() == [4.0, 6.0, np.inf]

    def test_n_dimensional_rays(self):
        rng = np.random.default_rng(7)
        d = unit(rng.normal(size=(4, 5, 3)))
        t = intersect_sphere(np.zeros(3), d, np.zeros(3), 2.0)
        assert t.shape == (4, 5)
        np.testing.assert_allclose(t, 2.0, rtol=REL)

    def test_degenerate_input_misses_without_nan(self):
        o = np.array([[0.0, 0.0, -5.0], [np.nan, 0.0, -5.0], [0.0, 0.0, -5.0]])
        d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
        t = intersect_sphere(o, d, np.zeros(3), 1.0)
        assert t.tolist() == [4.0, np.inf, np.inf]
        for radius in (0.0, -1.0, np.nan):
            assert np.isinf(intersect_sphere(o, d, np.zeros(3), radius)).all()


class TestIntersectPlane:
    def test_random_rays_hit_at_the_constructed_distance(self):
        rng = np.random.default_rng(10)
        n = 200
        normal = unit(rng.normal(size=3))
        point = rng.uniform(-3, 3, size=3)
        p = point + 5 * random_perpendicular_unit(rng, normal, n) * rng.uniform(0, 1, size=(n, 1))
        d = unit(rng.normal(size=(n, 3)))
        d = d[np.abs(d @ normal) > 0.1]
        p = p[: len(d)]
        T = rng.uniform(0.1, 10, size=len(d))
        o = p - T[:, None] * d
        t = intersect_plane(o, d, point, 3.0 * normal)
        np.testing.assert_allclose(t, np.linalg.norm(p - o, axis=1), rtol=REL)

    def test_parallel_and_in_plane_rays_miss(self):
        o = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.3, 0.1, -2.0]])
        d = unit(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1e-14]]))
        assert np.isinf(intersect_plane(o, d, np.zeros(3), [0.0, 0.0, 1.0])).all()

    def test_plane_behind_and_t_min(self):
        o = np.array([0.0, 0.0, 1.0])
        assert np.isinf(intersect_plane(o, [0.0, 0.0, 1.0], np.zeros(3), [0.0, 0.0, 1.0]))
        assert np.isinf(intersect_plane(o, [0.0, 0.0, -1.0], np.zeros(3), [0.0, 0.0, 1.0], t_min=1.0))
        assert float(intersect_plane(o, [0.0, 0.0, -1.0], np.zeros(3), [0.0, 0.0, 1.0], t_min=0.999)) == 1.0

    def test_zero_normal_never_hits(self):
        assert np.isinf(intersect_plane([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], np.zeros(3), np.zeros(3)))


class TestIntersectRectangle:
    def frame(self, rng):
        R = random_rotation(rng)
        u_hat, v_hat, n_hat = R[:, 0], R[:, 1], R[:, 2]  # v = n x u for a proper rotation
        centre = rng.uniform(-2, 2, size=3)
        half = np.array([0.7, 1.9])
        # A non-unit normal and a u_axis with a component along the normal (to be discarded).
        return centre, 2.5 * n_hat, 1.7 * u_hat + 0.4 * n_hat, half, u_hat, v_hat, n_hat

    def rays_to(self, rng, targets, n_hat):
        d = unit(rng.normal(size=targets.shape))
        d = np.where((np.abs(d @ n_hat) < 0.1)[:, None], n_hat, d)
        T = rng.uniform(0.2, 20, size=len(targets))
        return targets - T[:, None] * d, d

    def test_random_interior_points(self):
        rng = np.random.default_rng(20)
        centre, normal, u_axis, half, u_hat, v_hat, n_hat = self.frame(rng)
        n = 300
        uv = rng.uniform(-1, 1, size=(n, 2))
        p = centre + uv[:, :1] * half[0] * u_hat + uv[:, 1:] * half[1] * v_hat
        o, d = self.rays_to(rng, p, n_hat)
        hit = intersect_rectangle(o, d, centre, normal, u_axis, half)
        np.testing.assert_allclose(hit.t, np.linalg.norm(p - o, axis=1), rtol=REL)
        np.testing.assert_allclose(hit.u, uv[:, 0], atol=BARY)
        np.testing.assert_allclose(hit.v, uv[:, 1], atol=BARY)

    def test_orientation_of_local_coordinates(self):
        # normal +z, u_axis +x: u grows along x, v along z x x = +y.
        hit = intersect_rectangle(
            [[1.0, 0.0, 1.0], [0.0, 2.0, 1.0]], [0.0, 0.0, -1.0], np.zeros(3), [0, 0, 1.0], [1.0, 0, 0], [2.0, 4.0]
        )
        assert hit.u.tolist() == [0.5, 0.0] and hit.v.tolist() == [0.0, 0.5]

    def test_just_outside_the_edges_misses_and_just_inside_hits(self):
        rng = np.random.default_rng(21)
        centre, normal, u_axis, half, u_hat, v_hat, n_hat = self.frame(rng)
        n = 200
        along = rng.uniform(-1, 1, size=n)
        side = rng.choice([-1.0, 1.0], size=n)
        on_u_edge = rng.uniform(size=n) < 0.5
        for edge, expect_hit in ((1 + OUTSIDE, False), (1 - OUTSIDE, True)):
            u = np.where(on_u_edge, side * edge, along)
            v = np.where(on_u_edge, along, side * edge)
            p = centre + u[:, None] * half[0] * u_hat + v[:, None] * half[1] * v_hat
            o, d = self.rays_to(rng, p, n_hat)
            t = intersect_rectangle(o, d, centre, normal, u_axis, half).t
            assert np.isfinite(t).all() if expect_hit else np.isinf(t).all()

    def test_parallel_rays_miss(self):
        hit = intersect_rectangle(
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]], [1.0, 0.0, 0.0], np.zeros(3), [0, 0, 1.0], [1.0, 0, 0], [1.0, 1.0]
        )
        assert np.isinf(hit.t).all() and hit.u.tolist() == [0.0, 0.0]

    def test_degenerate_rectangles_never_hit(self):
        o, d = [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]
        for normal, u_axis, half in (
            ([0, 0, 0.0], [1.0, 0, 0], [1.0, 1.0]),
            ([0, 0, 1.0], [0, 0, 2.0], [1.0, 1.0]),
            ([0, 0, 1.0], [1.0, 0, 0], [0.0, 1.0]),
            ([0, 0, 1.0], [1.0, 0, 0], [1.0, -1.0]),
        ):
            assert np.isinf(intersect_rectangle(o, d, np.zeros(3), normal, u_axis, half).t)


class TestIntersectDisk:
    def test_random_interior_points_and_just_outside_the_rim(self):
        rng = np.random.default_rng(30)
        R = random_rotation(rng)
        u_hat, v_hat, n_hat = R[:, 0], R[:, 1], R[:, 2]
        centre = rng.uniform(-2, 2, size=3)
        radius = 1.3
        n = 300
        phi = rng.uniform(0, 2 * np.pi, size=n)
        for rho, expect_hit in ((np.sqrt(rng.uniform(size=n)), True), (np.full(n, 1 + OUTSIDE), False)):
            p = centre + (radius * rho)[:, None] * (np.cos(phi)[:, None] * u_hat + np.sin(phi)[:, None] * v_hat)
            d = unit(rng.normal(size=(n, 3)))
            d = np.where((np.abs(d @ n_hat) < 0.1)[:, None], -n_hat, d)
            o = p - rng.uniform(0.2, 20, size=(n, 1)) * d
            t = intersect_disk(o, d, centre, -0.5 * n_hat, radius)
            if expect_hit:
                np.testing.assert_allclose(t, np.linalg.norm(p - o, axis=1), rtol=REL)
            else:
                assert np.isinf(t).all()

    def test_parallel_rays_and_degenerate_disks_miss(self):
        o = np.array([[-2.0, 0.0, 0.0], [-2.0, 0.0, 0.1]])
        assert np.isinf(intersect_disk(o, [1.0, 0, 0], np.zeros(3), [0, 0, 1.0], 1.0)).all()
        for normal, radius in (([0, 0, 0.0], 1.0), ([0, 0, 1.0], 0.0), ([0, 0, 1.0], -1.0)):
            assert np.isinf(intersect_disk([0, 0, 1.0], [0, 0, -1.0], np.zeros(3), normal, radius))

    def test_starting_on_the_disk_with_t_min_does_not_self_hit(self):
        o = np.array([[0.2, 0.3, 0.0], [0.2, 0.3, 0.0]])
        d = unit(np.array([[0.1, 0.2, 1.0], [0.1, 0.2, -1.0]]))
        assert np.isinf(intersect_disk(o, d, np.zeros(3), [0, 0, 1.0], 1.0, t_min=1e-9)).all()


def brute_force_triangles(o, d, v0, v1, v2, t_min=0.0):
    """Nearest hit by solving [-d e1 e2] (t, b1, b2) = o - v0 for every ray-triangle pair."""
    e1, e2 = v1 - v0, v2 - v0
    n, m = len(o), len(v0)
    A = np.empty((n, m, 3, 3))
    A[..., 0] = -d[:, None, :]
    A[..., 1] = e1[None]
    A[..., 2] = e2[None]
    rhs = o[:, None, :] - v0[None]
    x = np.linalg.solve(A, rhs[..., None])[..., 0]
    t, b1, b2 = x[..., 0], x[..., 1], x[..., 2]
    inside = (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > t_min)
    t = np.where(inside, t, np.inf)
    j = np.argmin(t, axis=1)
    rows = np.arange(n)
    t_best = t[rows, j]
    hit = np.isfinite(t_best)
    return t_best, np.where(hit, j, -1), np.where(hit, b1[rows, j], 0.0), np.where(hit, b2[rows, j], 0.0)


def random_scene(rng, n_rays, n_tris):
    v0 = rng.uniform(-1, 1, size=(n_tris, 3))
    v1 = v0 + rng.uniform(-0.6, 0.6, size=(n_tris, 3))
    v2 = v0 + rng.uniform(-0.6, 0.6, size=(n_tris, 3))
    o = unit(rng.normal(size=(n_rays, 3))) * rng.uniform(2.5, 4, size=(n_rays, 1))
    d = unit(rng.uniform(-1, 1, size=(n_rays, 3)) - o)
    return o, d, v0, v1, v2


def tessellated_square(k: int, R: np.ndarray, offset: np.ndarray):
    """A k x k grid of unit squares, each split along a diagonal into two triangles, moved by R."""
    g = np.arange(k + 1, dtype=float)
    X, Y = np.meshgrid(g, g, indexing="ij")
    grid = np.stack([X, Y, np.zeros_like(X)], axis=-1) @ R.T + offset  # (k+1, k+1, 3)
    a, b, c, e = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
    v0 = np.concatenate([a.reshape(-1, 3), a.reshape(-1, 3)])
    v1 = np.concatenate([b.reshape(-1, 3), c.reshape(-1, 3)])
    v2 = np.concatenate([c.reshape(-1, 3), e.reshape(-1, 3)])
    return grid, v0, v1, v2


class TestIntersectTriangles:
    def test_matches_brute_force_linear_solve(self):
        rng = np.random.default_rng(40)
        o, d, v0, v1, v2 = random_scene(rng, 300, 40)
        hit = intersect_triangles(o, d, v0, v1, v2)
        t, index, b1, b2 = brute_force_triangles(o, d, v0, v1, v2)
        assert (index >= 0).sum() > 100 and (index < 0).sum() > 10
        np.testing.assert_array_equal(hit.index, index)
        np.testing.assert_allclose(hit.t, t, rtol=1e-10)
        np.testing.assert_allclose(hit.b1, b1, atol=BARY)
        np.testing.assert_allclose(hit.b2, b2, atol=BARY)

    def test_hit_point_from_barycentrics(self):
        rng = np.random.default_rng(41)
        o, d, v0, v1, v2 = random_scene(rng, 200, 30)
        hit = intersect_triangles(o, d, v0, v1, v2)
        h = hit.index >= 0
        j = hit.index[h]
        p_bary = (1 - hit.b1[h, None] - hit.b2[h, None]) * v0[j] + hit.b1[h, None] * v1[j] + hit.b2[h, None] * v2[j]
        np.testing.assert_allclose(o[h] + hit.t[h, None] * d[h], p_bary, atol=1e-12)

    def test_chunking_gives_identical_results(self):
        rng = np.random.default_rng(42)
        o, d, v0, v1, v2 = random_scene(rng, 60, 23)
        reference = intersect_triangles(o, d, v0, v1, v2, chunk_elements=10**9)
        for chunk in (1, 7, 23, 100, 1000):
            hit = intersect_triangles(o, d, v0, v1, v2, chunk_elements=chunk)
            for a, b in zip(hit, reference):
                np.testing.assert_array_equal(a, b)

    def test_two_sided(self):
        v0, v1, v2 = np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        o = np.array([[0.2, 0.2, 1.0], [0.2, 0.2, -1.0]])
        d = np.array([[0, 0, -1.0], [0, 0, 1.0]])
        hit = intersect_triangles(o, d, v0, v1, v2)
        assert hit.t.tolist() == [1.0, 1.0] and hit.index.tolist() == [0, 0]

    @pytest.mark.parametrize("seed", [50, 51, 52])
    def test_watertight_on_shared_edges_and_vertices(self, seed):
        # Rays aimed at interior vertices, at points on interior grid edges and on the diagonals of
        # a tessellated square in a random pose (vertices not exactly representable) all hit.
        rng = np.random.default_rng(seed)
        k = 4
        R = random_rotation(rng)
        offset = rng.uniform(-3, 3, size=3)
        grid, v0, v1, v2 = tessellated_square(k, R, offset)
        targets = [grid[1:-1, 1:-1].reshape(-1, 3)]  # interior vertices
        s = rng.uniform(0, 1, size=(k - 1, k, 1))
        targets.append((grid[1:-1, :-1] + s * (grid[1:-1, 1:] - grid[1:-1, :-1])).reshape(-1, 3))  # edges along y
        s = rng.uniform(0, 1, size=(k, k - 1, 1))
        targets.append((grid[:-1, 1:-1] + s * (grid[1:, 1:-1] - grid[:-1, 1:-1])).reshape(-1, 3))  # edges along x
        s = rng.uniform(0, 1, size=(k, k, 1))
        targets.append((grid[:-1, :-1] + s * (grid[1:, 1:] - grid[:-1, :-1])).reshape(-1, 3))  # diagonals
        p = np.repeat(np.concatenate(targets), 20, axis=0)
        n_hat = R[:, 2]
        d = unit(rng.normal(size=p.shape))
        d = np.where((np.abs(d @ n_hat) < 0.05)[:, None], n_hat, d)
        o = p - rng.uniform(0.5, 30, size=(len(p), 1)) * d
        hit = intersect_triangles(o, d, v0, v1, v2)
        assert (hit.index >= 0).all()
        np.testing.assert_allclose(hit.t, np.linalg.norm(p - o, axis=1), rtol=REL)

    def test_just_outside_the_mesh_boundary_misses(self):
        rng = np.random.default_rng(53)
        k = 3
        R = random_rotation(rng)
        grid, v0, v1, v2 = tessellated_square(k, R, np.zeros(3))
        along = rng.uniform(0, k, size=200)
        local = np.stack([along, np.full(200, -OUTSIDE * k), np.zeros(200)], axis=1)
        local[100:, :2] = local[100:, 1::-1] + [k * (1 + 2 * OUTSIDE), 0.0]  # beyond x = k
        p = local @ R.T
        d = unit(rng.normal(size=p.shape))
        d = np.where((np.abs(d @ R[:, 2]) < 0.1)[:, None], R[:, 2], d)
        o = p - 3.0 * d
        assert (intersect_triangles(o, d, v0, v1, v2).index < 0).all()

    def test_degenerate_triangles_never_hit(self):
        # Collinear (not exactly representable), coincident and zero-edge triangles in front of a
        # valid one: only the valid one (index 3) is hit.
        third = 1.0 / 3.0
        v0 = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.0, 0.0], [-5.0, -5.0, -1.0]])
        v1 = np.array([[third, third, 0.0], [0.1, 0.1, 0.0], [0.0, 0.0, 0.0], [5.0, -5.0, -1.0]])
        v2 = np.array([[0.7, 0.7, 0.0], [0.1, 0.1, 0.0], [1.0, 1.0, 0.0], [0.0, 5.0, -1.0]])
        s = np.linspace(0.0, 0.7, 15)
        p = np.stack([s, s, np.zeros_like(s)], axis=1)
        for d in ([0.0, 0.0, -1.0], unit(np.array([0.3, -0.2, -1.0]))):
            o = p - 2.0 * np.asarray(d)
            hit = intersect_triangles(o, d, v0, v1, v2)
            assert (hit.index == 3).all()

    def test_rays_in_or_parallel_to_the_plane_miss(self):
        v0, v1, v2 = np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        o = np.array([[-1.0, 0.2, 0.0], [-1.0, 0.2, 1e-3], [0.1, 0.1, 0.0]])
        d = unit(np.array([[1.0, 0.1, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]))
        hit = intersect_triangles(o, d, v0, v1, v2)
        assert np.isinf(hit.t).all() and (hit.index == -1).all()

    def test_starting_on_a_triangle_with_t_min_does_not_self_hit(self):
        rng = np.random.default_rng(54)
        R = random_rotation(rng)
        _, v0, v1, v2 = tessellated_square(2, R, rng.uniform(-1, 1, size=3))
        b = rng.dirichlet([1, 1, 1], size=100)
        j = rng.integers(0, len(v0), size=100)
        o = b[:, :1] * v0[j] + b[:, 1:2] * v1[j] + b[:, 2:] * v2[j]
        d = unit(rng.normal(size=(100, 3)))
        d = np.where((np.abs(d @ R[:, 2]) < 0.1)[:, None], R[:, 2], d)
        hit = intersect_triangles(o, d, v0, v1, v2, t_min=1e-9)
        assert (hit.index == -1).all()

    def test_bounding_sphere_pre_test_does_not_change_results(self):
        rng = np.random.default_rng(55)
        o, d, v0, v1, v2 = random_scene(rng, 300, 20)
        d[::3] = unit(rng.normal(size=d[::3].shape))  # many rays that miss everything
        verts = np.concatenate([v0, v1, v2])
        centre = verts.mean(axis=0)
        radius = np.max(np.linalg.norm(verts - centre, axis=1))
        plain = intersect_triangles(o, d, v0, v1, v2)
        bounded = intersect_triangles(o, d, v0, v1, v2, bounds=(centre, radius))
        for a, b in zip(plain, bounded):
            np.testing.assert_array_equal(a, b)
        assert np.isinf(intersect_sphere(o, d, centre, radius)).sum() > 20

    def test_t_min_per_ray_and_n_dimensional_rays(self):
        v0 = np.array([[-1.0, -1.0, 1.0], [-1.0, -1.0, 2.0]])
        v1 = v0 + [2.0, 0.0, 0.0]
        v2 = v0 + [0.0, 2.0, 0.0]
        d = np.broadcast_to([0.0, 0.0, 1.0], (2, 3, 3))
        t_min = np.array([[0.0, 1.5, 2.5], [0.5, 1.0, 2.0]])
        hit = intersect_triangles(np.zeros(3), d, v0, v1, v2, t_min=t_min)
        assert hit.t.shape == (2, 3)
        assert hit.t.tolist() == [[1.0, 2.0, np.inf], [1.0, 2.0, np.inf]]
        assert hit.index.tolist() == [[0, 1, -1], [0, 1, -1]]

    def test_no_triangles_and_nan_rays_miss(self):
        o = np.array([[0.2, 0.2, 1.0], [np.nan, 0.2, 1.0]])
        empty = np.zeros((0, 3))
        hit = intersect_triangles(o, [0.0, 0.0, -1.0], empty, empty, empty)
        assert np.isinf(hit.t).all() and (hit.index == -1).all()
        hit = intersect_triangles(o, [0.0, 0.0, -1.0], np.zeros(3), [1.0, 0, 0], [0, 1.0, 0])
        assert hit.index.tolist() == [0, -1] and not np.isnan(hit.b1).any()

    def test_scratch_memory_is_bounded(self):
        rng = np.random.default_rng(56)
        o, d, v0, v1, v2 = random_scene(rng, 4000, 1000)  # 4e6 ray-triangle pairs
        tracemalloc.start()
        try:
            intersect_triangles(o, d, v0, v1, v2)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 200e6


def test_edge_tolerance_is_tiny():
    assert 0 < EDGE_TOLERANCE <= 1e-9
