"""
The lightlab renderer
=====================

A float64, deterministic ray caster for :class:`~lightlab.scene.schema.Scene`: exact ray-shape
intersection, direct illumination from every light type with shadows, ambient, the seed's
clamping, fog, and the three shading models of meshes. It evaluates only the terms a scene has:
no shadow rays without occluders, no specular work for Lambertian shapes, no fog pass without fog.

Conventions shared with the Mitsuba bridge (Mitsuba 3's own):

- Shapes are one-sided: seen from behind (the side opposite their normal; the inside of a sphere)
  they reflect nothing, like Mitsuba's BSDFs without ``twosided``.
- Area emitters radiate Le from their front side only; a camera ray that hits an emitter's front
  sees Le plus what the emitter's surface reflects.
- Missed rays see black (with fog: the fog colour, f(inf) = 0).

Area lights: at a point that no shape can shadow from the emitter (a conservative test per shape:
plane sides and bounding cones, :meth:`Renderer._may_shadow`) a Lambertian receiver's irradiance
comes from the closed forms of :mod:`lightlab.physics.radiometry` (exact); otherwise the outgoing
radiance ``integral f Le cos_r cos_e / r^2 dA`` is integrated with a tensor Gauss-Legendre rule of
``samples x samples`` nodes over the emitter (rectangle: its two sides; disk: radius with r dr and
angle; sphere: cos(theta) and angle), with shadow rays to every node only at the points some shape
may shadow. While rendering to a tolerance, a rectangle lamp is integrated instead over the part of
it each point sees, its horizon and one sphere's shadow located exactly, to an error estimate
(:mod:`lightlab.render.visible_lamp`).

Meshes of 64 triangles or more are intersected through clusters of 16 nearby triangles, built once
per renderer (:func:`lightlab.render.intersect.triangle_clusters`); small scenes without meshes are
traced in whole-row passes of up to :data:`RAYS_PER_PASS` rays. ``render(camera, tolerance=...)``
renders to an error instead of a sample count (:mod:`lightlab.render.tolerance`).
Its error for smooth integrands falls faster than any power of ``samples``; measured in
``tests/render/test_renderer.py``.

Shading models of meshes: ``flat`` uses the face normal; ``phong`` interpolates vertex normals
and lights every pixel; ``gouraud`` lights the vertices (vertex normal, view direction from the
vertex to the camera) and interpolates the resulting radiance, so highlights between vertices are
lost, as the seed shows.

Precision: ``Renderer(scene, dtype=np.float32)`` (and ``render``/``probe`` with ``dtype``) runs
every array computation in float32 -- rays, intersections, shading, lights, BRDFs, area-light
closed forms and quadrature, fog, pixel integration -- with float32's own tolerances (shadow-ray
offset :data:`RAY_EPSILON_FLOAT32`, edge tolerance, culling margins; a shadow ray to an area
light's node ignores that convex emitter, whose own surface the lifted origin would otherwise
meet early). The default, float64, is unchanged. A radiance beyond the precision's range is
capped at its largest float, where it then stays (a saturated irradiance or BRDF value saturates
what is computed from it), and a scene value that does not fit is clipped (or flushed to 0): the
image then says ``overflow=True`` (never a silent Inf or 0). Area-light quadrature rules, camera
footprint nodes and edge-refinement sample positions are built in float64 and rounded to float32
(they are the rule, like tabulated Gauss nodes); everything evaluated at them runs in float32.

- :class:`Renderer`, :class:`Image`, :class:`ProbeResult`; :func:`render`, :func:`probe`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lightlab.physics.arrays import as_float_array, dot_rows, float_dtype, float_max, norm_rows
from lightlab.physics.brdfs.blinn_phong import BlinnPhong
from lightlab.physics.brdfs.lambert import Lambert
from lightlab.physics.brdfs.microfacet import Microfacet
from lightlab.physics.brdfs.user import UserBRDF
from lightlab.physics.illumination import phong_illumination, shading_frame
from lightlab.physics.radiometry import irradiance_disk, irradiance_polygon, irradiance_sphere
from lightlab.render import intersect as ix
from lightlab.render.camera import pixel_directions, primary_rays
from lightlab.render.tolerance import discontinuous_pixels, render_to_tolerance
from lightlab.render.polygon_shadow import MAX_OCCLUDERS, shadowed_polygon_irradiance
from lightlab.render.visible_lamp import visible_lamp_integral
from lightlab.scene.schema import AreaLight, Camera, Disk, Mesh, Rectangle, Scene, Sphere, orthonormal_basis

__all__ = ["Renderer", "Image", "ProbeResult", "render", "probe", "RAY_EPSILON", "RAY_EPSILON_FLOAT32"]

RAY_EPSILON = 1e-9
"""Relative offset (times 1 + |p|) of shadow-ray origins from the surface, against self-hits."""

RAY_EPSILON_FLOAT32 = 1500 * 2.0**-24
"""float32 counterpart of :data:`RAY_EPSILON` (8.9e-5): Mitsuba 3's ``math::RayEpsilon<float>``
(1500 float32 epsilons); 1e-9 is below float32's resolution, so shadow rays would hit their own
surface."""

_MARGINS = {
    np.dtype(np.float64): (1e-9, 1e-9, 1e-12, 1e-9),
    np.dtype(np.float32): (1e-5, 1e-5, 1e-12, 64 * 2.0**-23),
}
"""Per precision: relative margin of culling cones and triangle bounding spheres, the angle (rad)
added to a cone, the absolute sphere margin (m), and the relative shortening of shadow segments.
float32's: 1e-5 (about 170 of its ulps) where float64's 1e-9 would round away."""

TILE = (8, 8)
"""Rows x columns of pixels traced at once in a scene with meshes: small tiles give narrow cones
of rays, which cull triangles well, and bound memory."""

RAYS_PER_PASS = 32768
"""Rays traced at once in a scene without meshes (no culling to gain from small tiles): whole rows
of pixels up to this many footprint nodes, so a small image is one vectorised pass and the fixed
cost of a render is a few dozen numpy calls, not a few dozen per 8 x 8 tile."""

LIT_KEY_MULTIPLIER = 998244353
"""The odd multiplier hashing the lit and kink bits into a surface key, apart from the shadow bits'
1000003 (so that no light count makes one kind of bit stand for the other)."""

CLUSTERED_TRIANGLES = 64
"""Meshes of at least this many triangles are intersected through clusters of nearby triangles
(:func:`lightlab.render.intersect.intersect_triangles_clustered`): a ray is tested against a
cluster's bounding sphere before any of its triangles."""

CLUSTER_SIZE = 16
"""Triangles per cluster."""

EDGE_SUBPIXELS = 8
"""Cells per axis of a pixel holding a discontinuity (see :meth:`Renderer._refine`)."""

EDGE_SUBSUBPIXELS = 8
"""Sub-pixels of a refined pixel that straddle a discontinuity themselves are resampled with an
m x m grid (so the error along an edge falls as 1/(n m) instead of 1/n)."""

EDGE_BISECTIONS = 12
"""Bisection steps locating where a discontinuity crosses a cell side (to 2^-12 of the cell)."""

EDGE_GROUP = 8
"""Refined pixels traced together (consecutive in a row, so their rays form a narrow cone)."""



Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Image:
    """A rendered radiance image.

    Attributes
    ----------
    camera
        The camera's name.
    radiance
        (H, W, 3) average radiance over each pixel footprint, W/m^2/sr, linear RGB, float64.
    spp
        Footprint nodes per pixel actually used (``k*k``).
    seconds
        Wall time of the render.
    dtype
        ``"float64"`` or ``"float32"``: the precision the image was computed in (and its array's).
    overflow
        True where some true value lies outside that precision's range: a radiance (or a factor of
        one: an irradiance, a BRDF value) reached its largest float, where it stays (saturated), or
        a nonzero scene value lies beyond its range (taken as that largest float, or below its
        smallest subnormal and so 0). Never a silent Inf or 0. Always False in float64, where every
        valid scene value fits and radiance beyond 1.8e308 is capped as in the physics core.
    error
        Rendered to a tolerance (:func:`lightlab.render.tolerance.render_to_tolerance`): (H, W, 3)
        the a-posteriori error estimate of each pixel and channel (W/m^2/sr); else None.
    tolerance
        Rendered to a tolerance: its figures (``tolerance``, ``estimated_error``, ``met``,
        ``nodes``, ``nodes_per_pixel``, ``edge_pixels``, ``max_order``, ``passes``, ...); else None.
    """

    camera: str
    radiance: np.ndarray
    spp: int
    seconds: float
    dtype: str = "float64"
    overflow: bool = False
    error: np.ndarray | None = None
    tolerance: dict | None = None

    @property
    def estimated_error(self) -> float | None:
        """The image's estimated relative L2 error (rendered to a tolerance), else None."""
        return None if self.tolerance is None else self.tolerance["estimated_error"]


@dataclass(frozen=True)
class ProbeResult:
    """Irradiance and outgoing radiance at a probe.

    Attributes
    ----------
    name, position, normal, view
        From the scene.
    E
        Irradiance (W/m^2, RGB) on the surface at the probe from every light (ambient included).
    L
        Outgoing radiance (W/m^2/sr, RGB) towards ``view`` (no fog: a probe measures the surface).
    overflow
        True where E or L reached the precision's largest float (capped there, as in
        :class:`Image`), or a scene value lies outside the precision's range.
    """

    name: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]
    view: tuple[float, float, float]
    E: np.ndarray
    L: np.ndarray
    overflow: bool = False

    def to_dict(self) -> dict:
        """JSON-ready fields (``overflow`` only when true)."""
        out = {"name": self.name, "position": list(self.position), "normal": list(self.normal),
               "view": list(self.view), "E": [float(v) for v in self.E], "L": [float(v) for v in self.L]}
        if self.overflow:
            out["overflow"] = True
        return out


@dataclass
class _Hits:
    t: np.ndarray
    shape: np.ndarray  # index into scene.shapes, -1 for a miss
    p: np.ndarray
    n_geo: np.ndarray  # geometric normal of the front side
    tri: np.ndarray    # triangle index for meshes, -1 otherwise
    b1: np.ndarray
    b2: np.ndarray


def _norm(v: np.ndarray) -> np.ndarray:
    return v / norm_rows(v)[..., None]


class Renderer:
    """Renders images and probes of one scene.

    Parameters
    ----------
    scene
        A loaded scene.
    dtype
        ``np.float64`` (default) or ``np.float32``: the precision of every computation; anything
        else is a ValueError.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> r = Renderer(load_scene("inverse_square"))
    >>> p = r.probes()[0]
    >>> d2 = float(np.dot(p.position, p.position))
    >>> bool(abs(p.E[0] * d2 - 1.0) < 1e-12)  # E = I / d^2 with I = 1 W/sr
    True
    """

    def __init__(self, scene: Scene, dtype=np.float64):
        self.dtype = float_dtype(dtype)
        self.wide = self.dtype == np.float64
        self.ray_epsilon = RAY_EPSILON if self.wide else RAY_EPSILON_FLOAT32
        self.margins = _MARGINS[self.dtype]
        self.scene = scene
        self.shapes = scene.shapes
        self.emitters = {light.shape: light for light in scene.area_lights}
        self.delta_lights = scene.delta_lights
        self.ambient = scene.ambient
        # shadows matter only when some shape can come between a point and a light
        self.any_occluder = scene.shadows and self._may_occlude()
        self.inputs_out_of_range = False if self.wide else _out_of_range(scene, self.dtype)
        self._saturated = False

    def _may_occlude(self) -> bool:
        if len(self.shapes) > 1:
            return True
        return any(isinstance(s, Mesh) for s in self.shapes)  # a mesh may shadow itself

    # -- geometry --------------------------------------------------------------------------
    def intersect(self, o: np.ndarray, d: np.ndarray, t_min: float | np.ndarray = 0.0,
                  skip: int | None = None) -> _Hits:
        """Nearest hit of rays (o, d) with the scene's shapes."""
        n = o.shape[0]
        dt = self.dtype
        best_t = np.full(n, np.inf, dtype=dt)
        best_shape = np.full(n, -1)
        tri = np.full(n, -1)
        b1 = np.zeros(n, dtype=dt)
        b2 = np.zeros(n, dtype=dt)
        for k, s in enumerate(self.shapes):
            if k == skip:
                continue
            if isinstance(s, Sphere):
                t = ix.intersect_sphere(o, d, s.centre, s.radius, t_min, dtype=dt)
            elif isinstance(s, Rectangle):
                t = ix.intersect_rectangle(o, d, s.centre, s.normal, s.tangent,
                                           (s.size[0] / 2, s.size[1] / 2), t_min, dtype=dt).t
            elif isinstance(s, Disk):
                t = ix.intersect_disk(o, d, s.centre, s.normal, s.radius, t_min, dtype=dt)
            else:
                m = s.mesh
                v = self._mesh_array(k, "vertices")
                f = m.faces
                if f.shape[0] >= CLUSTERED_TRIANGLES:
                    cc, cr, members = self._clusters(k)
                    sel = self._cone_cull(k, o, d, (cc, cr))
                    if sel is not None and sel.size == 0:
                        continue
                    if sel is not None:
                        cc, cr, members = cc[sel], cr[sel], members[sel]
                    v0, v1, v2 = self._triangle_vertices(k)
                    sc, sr = self._triangle_spheres(k)
                    hit = ix.intersect_triangles_clustered(o, d, v0, v1, v2, sc, sr, cc, cr, members, t_min, dtype=dt,
                                                           prepared=self._triangle_vertices(k, prepared=True))
                    t = hit.t
                    closer = t < best_t
                    tri = np.where(closer, hit.index, tri)
                    b1 = np.where(closer, hit.b1, b1)
                    b2 = np.where(closer, hit.b2, b2)
                    best_t = np.where(closer, t, best_t)
                    best_shape = np.where(closer, k, best_shape)
                    continue
                faces = self._cone_cull(k, o, d)
                if faces is not None and faces.size == 0:
                    continue
                ff = f if faces is None else f[faces]
                sc, sr = self._triangle_spheres(k)
                if faces is not None:
                    sc, sr = sc[faces], sr[faces]
                hit = ix.intersect_triangles_culled(o, d, v[ff[:, 0]], v[ff[:, 1]], v[ff[:, 2]], sc, sr, t_min,
                                                    dtype=dt)
                index = hit.index if faces is None else np.where(hit.index >= 0, faces[np.maximum(hit.index, 0)], -1)
                t = hit.t
                closer = t < best_t
                tri = np.where(closer, index, tri)
                b1 = np.where(closer, hit.b1, b1)
                b2 = np.where(closer, hit.b2, b2)
            closer = t < best_t
            if not isinstance(s, Mesh):
                tri = np.where(closer, -1, tri)
            best_t = np.where(closer, t, best_t)
            best_shape = np.where(closer, k, best_shape)
        hit = best_shape >= 0
        p = o + np.where(hit, best_t, 0.0)[:, None] * d
        n_geo = np.zeros_like(p)
        for k, s in enumerate(self.shapes):
            sel = best_shape == k
            if not sel.any():
                continue
            if isinstance(s, Sphere):
                n_geo[sel] = _norm(p[sel] - np.asarray(s.centre, dtype=dt))
            elif isinstance(s, (Rectangle, Disk)):
                n_geo[sel] = np.asarray(s.normal)
            else:
                n_geo[sel] = self._mesh_array(k, "face_normals")[tri[sel]]
        return _Hits(best_t, best_shape, p, n_geo, tri, b1, b2)

    def _mesh_array(self, k: int, name: str) -> np.ndarray:
        """A mesh's ``vertices``, ``face_normals`` or ``vertex_normals`` in the working precision."""
        a = getattr(self.shapes[k].mesh, name)
        if self.wide:
            return a
        cache = self.__dict__.setdefault("_mesh_arrays", {})
        if (k, name) not in cache:
            cache[k, name] = as_float_array(a, self.dtype)
        return cache[k, name]

    def _triangle_spheres(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        cache = self.__dict__.setdefault("_tri_spheres", {})
        if k not in cache:
            m = self.shapes[k].mesh
            tri = self._mesh_array(k, "vertices")[m.faces]  # (F, 3, 3)
            c = tri.mean(axis=1)
            r = np.sqrt(np.max(np.sum((tri - c[:, None, :]) ** 2, axis=-1), axis=1))
            rel, _, absolute, _ = self.margins
            cache[k] = (c, r * (1 + rel) + absolute)
        return cache[k]

    def _triangle_vertices(self, k: int, prepared: bool = False) -> tuple[np.ndarray, ...]:
        """Mesh k's triangles' three vertices (F, 3) each, in the working precision, or with
        ``prepared`` their :func:`lightlab.render.intersect.prepare_triangles` (both once)."""
        cache = self.__dict__.setdefault("_tri_vertices", {})
        if k not in cache:
            v = self._mesh_array(k, "vertices")
            f = self.shapes[k].mesh.faces
            corners = (v[f[:, 0]], v[f[:, 1]], v[f[:, 2]])
            cache[k] = (corners, ix.prepare_triangles(*corners))
        return cache[k][1 if prepared else 0]

    def _clusters(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mesh k's triangle clusters (:func:`lightlab.render.intersect.triangle_clusters`), once:
        the scene's intersection acceleration, built with the renderer and reused by every camera,
        probe and check it renders."""
        cache = self.__dict__.setdefault("_tri_clusters", {})
        if k not in cache:
            c, r = (np.asarray(a, dtype=np.float64) for a in self._triangle_spheres(k))
            cc, cr, members = ix.triangle_clusters(c, r, CLUSTER_SIZE)
            rel, _, absolute, _ = self.margins  # float32: its own margins, beyond its rounding
            cache[k] = (cc.astype(self.dtype), (cr * (1 + rel) + absolute).astype(self.dtype), members)
        return cache[k]

    def _cone_cull(self, k: int, o: np.ndarray, d: np.ndarray,
                   spheres: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray | None:
        """Faces of mesh k (or, given ``spheres``, those spheres) that rays sharing one origin can
        hit (None: rays do not share one).

        The rays lie in a cone about their mean direction; a triangle's bounding sphere that is
        entirely outside the cone cannot be hit. Exact culling, never drops a hit.
        """
        if o.shape[0] < 2 or not np.all(o == o[0]):
            return None
        axis = d.sum(axis=0)
        na = np.linalg.norm(axis)
        if na < 1e-12:
            return None
        axis = axis / na
        cos_max = float(np.min(d @ axis))
        if cos_max <= 0.0:
            return None
        half = math.acos(min(1.0, cos_max))
        c, r = self._triangle_spheres(k) if spheres is None else spheres
        to = c - o[0]
        dist = norm_rows(to)
        inside = dist <= r
        floor = 1e-300 if self.wide else float(np.finfo(self.dtype).tiny)
        ang = np.arccos(np.clip((to @ axis) / np.maximum(dist, floor), -1.0, 1.0))
        widen = np.arcsin(np.clip(r / np.maximum(dist, floor), 0.0, 1.0))
        return np.nonzero(inside | (ang <= half + widen + self.margins[1]))[0]

    def visible(self, p: np.ndarray, n_geo: np.ndarray, wi: np.ndarray, dist: np.ndarray,
                source: np.ndarray | None = None, skip: int | None = None) -> np.ndarray:
        """1 where the segment from p (lifted off its surface) along wi for dist is unblocked, else 0.

        ``source``: the light's position when it is a point; the rays are then cast from it back to
        the points (one common origin, so meshes are culled), which asks the same question.
        ``skip``: a shape index that cannot block (an area light's own emitter, for its nodes).
        """
        if not self.any_occluder:
            return np.ones(p.shape[0], dtype=self.dtype)
        scale = self.ray_epsilon * (1.0 + norm_rows(p))
        side = np.sign(dot_rows(n_geo, wi))
        o = p + (side * scale)[:, None] * n_geo
        shorten = 1.0 - self.margins[3]
        if source is not None and p.shape[0] > 1:
            source = np.asarray(source, dtype=self.dtype)
            to = o - source
            seg = norm_rows(to)
            back = to / np.maximum(seg, 1e-300 if self.wide else float(np.finfo(self.dtype).tiny))[:, None]
            hits = self.intersect(np.broadcast_to(source, o.shape).copy(), back, t_min=0.0)
            return (hits.t >= seg * shorten - scale).astype(self.dtype)
        hits = self.intersect(o, wi, t_min=0.0, skip=skip)
        with np.errstate(over="ignore"):
            return (hits.t >= dist * shorten - scale).astype(self.dtype)

    # -- shading ---------------------------------------------------------------------------
    def _direct(self, shape, p, n_shade, n_geo, wo, shadow_bits: np.ndarray | None = None) -> np.ndarray:
        """Radiance from delta lights, ambient and area lights at points of one shape.

        ``shadow_bits``, when given, receives bit k set where delta light k is blocked (the
        renderer refines pixels whose footprint crosses a shadow boundary).
        """
        lights = self.delta_lights
        visibility = None
        if self.any_occluder and lights:
            visibility = []
            for k, light in enumerate(lights):
                ill = self._illuminate(light, p)
                vis = self.visible(p, n_geo, ill.wi, ill.distance, _source(light))
                visibility.append(vis)
                if shadow_bits is not None:
                    shadow_bits |= (vis < 0.5).astype(np.int64) << min(k, 62)
        if self.wide:
            L = phong_illumination(p, n_shade, wo, shape.bsdf, lights, ambient=self.ambient, visibility=visibility)
        else:
            L = phong_illumination(p, n_shade, wo, shape.bsdf, lights, ambient=self.ambient, visibility=visibility,
                                   dtype=self.dtype)
        for light in self.scene.area_lights:
            if light.shape == shape.name:
                continue  # a planar or convex emitter does not light itself
            with np.errstate(over="ignore"):
                L = L + self._area(light, shape, p, n_shade, n_geo, wo)
            if not self.wide:
                L = np.minimum(L, self._big)
        if self.scene.clamp is not None:
            L = np.clip(L, 0.0, self.scene.clamp)
        return L

    def _illuminate(self, light, p: np.ndarray):
        """``light.illuminate(p)`` in the working precision."""
        return light.illuminate(p) if self.wide else light.illuminate(p, dtype=self.dtype)

    @property
    def _big(self) -> float:
        return float_max(self.dtype)

    def _area_closed_form(self, light: AreaLight, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        s = self.scene.shape(light.shape)
        if self.wide:
            if isinstance(s, Rectangle):
                E = irradiance_polygon(1.0, p, n, s.corners())
            elif isinstance(s, Disk):
                E = irradiance_disk(1.0, p, n, s.centre, s.normal, s.radius)
            else:
                E = irradiance_sphere(1.0, p, n, s.centre, s.radius)
            return np.asarray(E)[..., None] * np.asarray(light.radiance)
        dt = self.dtype
        if isinstance(s, Rectangle):
            E = irradiance_polygon(1.0, p, n, s.corners(), dtype=dt)
        elif isinstance(s, Disk):
            E = irradiance_disk(1.0, p, n, s.centre, s.normal, s.radius, dtype=dt)
        else:
            E = irradiance_sphere(1.0, p, n, s.centre, s.radius, dtype=dt)
        return self._times_radiance(np.asarray(E)[..., None], light)

    def _times_radiance(self, x: np.ndarray, light: AreaLight) -> np.ndarray:
        """x * Le in the working precision; float32: capped, and saturated where Le is beyond it."""
        Le = as_float_array(light.radiance, self.dtype)
        if self.wide:
            return x * Le
        big = self._big
        beyond = np.asarray([abs(c) > big for c in light.radiance])
        with np.errstate(over="ignore"):
            return np.where((x > 0) & (beyond | (x >= big)), big, np.minimum(x * Le, big))

    def _area_nodes(self, light: AreaLight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Quadrature nodes y (Q, 3), emitter normals (Q, 3) and area weights (Q,) (m^2)."""
        key = ("nodes", light.shape, light.samples)
        cache = self.__dict__.setdefault("_area_cache", {})
        if key not in cache:
            cache[key] = tuple(as_float_array(a, self.dtype) for a in self._area_nodes64(light))
        return cache[key]

    def _area_nodes64(self, light: AreaLight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The quadrature rule of :meth:`_area_nodes` in float64 (rounded to the working precision
        there: the nodes and weights are the rule, like Gauss-Legendre's tabulated nodes)."""
        s = self.scene.shape(light.shape)
        k = light.samples
        x, w = np.polynomial.legendre.leggauss(k)
        if isinstance(s, Rectangle):
            a = x[:, None] * s.size[0] / 2
            b = x[None, :] * s.size[1] / 2
            y = (np.asarray(s.centre) + a[..., None] * np.asarray(s.tangent) + b[..., None] * s.bitangent).reshape(-1, 3)
            wt = (np.outer(w, w) * s.size[0] * s.size[1] / 4).ravel()
            nrm = np.broadcast_to(np.asarray(s.normal), y.shape)
        elif isinstance(s, Disk):
            u, v = (np.asarray(c) for c in orthonormal_basis(s.normal))
            r = 0.5 * (x + 1) * s.radius
            wr = 0.5 * w * s.radius * r  # r dr
            phi = 2 * math.pi * (np.arange(2 * k) + 0.5) / (2 * k)  # periodic: midpoint rule is spectral
            wphi = np.full(2 * k, 2 * math.pi / (2 * k))
            y = (np.asarray(s.centre) + r[:, None, None] * (np.cos(phi)[None, :, None] * u + np.sin(phi)[None, :, None] * v)).reshape(-1, 3)
            wt = np.outer(wr, wphi).ravel()
            nrm = np.broadcast_to(np.asarray(s.normal), y.shape)
        else:
            ct = x  # cos(theta) in [-1, 1]
            st = np.sqrt(1 - ct * ct)
            phi = 2 * math.pi * (np.arange(2 * k) + 0.5) / (2 * k)
            dirs = np.stack([st[:, None] * np.cos(phi)[None, :], st[:, None] * np.sin(phi)[None, :],
                             np.broadcast_to(ct[:, None], (k, 2 * k))], axis=-1).reshape(-1, 3)
            y = np.asarray(s.centre) + s.radius * dirs
            wt = (np.outer(w, np.full(2 * k, 2 * math.pi / (2 * k))) * s.radius ** 2).ravel()
            nrm = dirs
        return y, np.ascontiguousarray(nrm), wt

    def _area(self, light: AreaLight, shape, p, n_shade, n_geo, wo) -> np.ndarray:
        """Radiance reflected from an area light: the closed form for a Lambertian receiver, else
        quadrature over the emitter; shadow rays only at the points some shape may shadow
        (:meth:`_may_shadow`), the others lit as if nothing stood between. While rendering to a
        tolerance (:attr:`emitter_tolerance` set, float64, a rectangle emitter), the quadrature is
        the visible lamp's (:mod:`lightlab.render.visible_lamp`) wherever at most one shape, a
        sphere, may shadow the point. A Lambertian receiver (float64) of a rectangle lamp that only
        rectangles may shadow (at most :data:`~lightlab.render.polygon_shadow.MAX_OCCLUDERS`) gets the
        exact irradiance of the lamp minus their shadows (:mod:`lightlab.render.polygon_shadow`),
        counted as ``exact``; one point at a time, in Python."""
        lambertian = not isinstance(shape.bsdf, UserBRDF) and (  # a user BRDF: its eval, by quadrature
            isinstance(shape.bsdf, Lambert) or not shape.bsdf.has_lobe or not any(shape.bsdf.ks))
        dt = self.dtype
        if self.any_occluder:
            shadowing = self._shadowing(light, shape, p)
            shadowed = shadowing.any(axis=1)
        else:
            shadowing, shadowed = None, np.zeros(p.shape[0], dtype=bool)
        out = np.zeros(p.shape, dtype=dt)
        emitter = self.scene.shape(light.shape)
        # the visible lamp's rules need an integrand smooth over the lamp: not Phong's lobe, whose
        # cutoff (r . wo = 0) is a kink inside it, nor a user's BRDF, which may have anything
        smooth = not isinstance(shape.bsdf, UserBRDF) and isinstance(shape.bsdf, (Lambert, BlinnPhong, Microfacet))
        fitted = (self.emitter_tolerance is not None and self.wide and isinstance(emitter, Rectangle)
                  and (smooth or lambertian))
        counts = self.emitter_points
        free = np.nonzero(~shadowed)[0]
        if free.size:
            if lambertian:
                E = self._area_closed_form(light, p[free], n_shade[free])
                facing = dot_rows(n_shade[free], wo[free]) > 0
                out[free] = np.where(facing[:, None], as_float_array(shape.bsdf.kd, dt) / math.pi * E, 0.0)
                counts["exact"] += free.size
            elif fitted:
                out[free] = self._visible_lamp(light, emitter, shape, p[free], n_shade[free], wo[free], None, False)[0]
            else:
                out[free] = self._area_quadrature(light, shape, p[free], n_shade[free], n_geo[free], wo[free], False)
                counts["fixed"] += free.size
        held = np.nonzero(shadowed)[0]
        if held.size and fitted:
            # one sphere the only shape that may shadow: its shadow on the lamp is an ellipse
            one = shadowing[held].sum(axis=1) == 1
            which = np.argmax(shadowing[held], axis=1)
            spheres = np.asarray([isinstance(s, Sphere) for s in self.shapes])
            by_sphere = one & spheres[which]
            for k in np.unique(which[by_sphere]):
                sel = held[by_sphere & (which == k)]
                sphere = self.shapes[int(k)]
                value, done = self._visible_lamp(light, emitter, shape, p[sel], n_shade[sel], wo[sel], sphere, lambertian)
                out[sel[done]] = value[done]
                shadowed[sel[done]] = False
            held = np.nonzero(shadowed)[0]
        if held.size and lambertian and self.wide and isinstance(emitter, Rectangle):
            # rectangles the only shapes that may shadow the point: the visible part of the lamp is the lamp
            # minus their shadows, each an intersection of half-spaces (exact, lightlab.render.polygon_shadow)
            rects = np.asarray([isinstance(s, Rectangle) for s in self.shapes])
            mine = shadowing[held]
            ok = ~(mine & ~rects).any(axis=1) & (mine.sum(axis=1) <= MAX_OCCLUDERS)
            if ok.any():
                corners = emitter.corners()
                Le = np.asarray(light.radiance, dtype=float)
                kd = np.asarray(shape.bsdf.kd, dtype=float)
                occluder_corners = {int(j): self.shapes[int(j)].corners()
                                    for j in np.nonzero(mine[ok].any(axis=0))[0]}
                for i in held[ok]:
                    occluders = [occluder_corners[int(j)] for j in np.nonzero(shadowing[i])[0]]
                    E = shadowed_polygon_irradiance(corners, p[i], n_shade[i], occluders)
                    out[i] = kd / math.pi * E * Le if float(np.dot(n_shade[i], wo[i])) > 0 else 0.0
                counts["exact"] += int(np.count_nonzero(ok))
                held = held[~ok]
        if held.size:
            out[held] = self._area_quadrature(light, shape, p[held], n_shade[held], n_geo[held], wo[held], True)
            counts["fixed"] += held.size
        return out

    emitter_tolerance: float | None = None
    """The relative error per point and channel of area-light integrals over the visible lamp
    (:mod:`lightlab.render.visible_lamp`); None (the default): each light's fixed ``samples``
    rule. :mod:`lightlab.render.tolerance` sets it for the duration of its render, and counts
    what each way integrated in :attr:`emitter_points` (so one Renderer is not to be shared by
    threads that render at the same time; worker processes each have their own)."""

    @property
    def emitter_points(self) -> dict:
        """Shading points lit by area lights, by how their light was integrated: ``exact`` (closed
        form), ``fitted`` (the visible lamp, within :attr:`emitter_tolerance`), ``unmet`` (the
        visible lamp, not within it), ``fixed`` (the fixed rule: its error is not estimated); and,
        where some were unmet, ``unmet_worst_relative``, the largest relative estimate among them."""
        return self.__dict__.setdefault("_emitter_points", {"exact": 0, "fitted": 0, "unmet": 0, "fixed": 0})

    def _visible_lamp(self, light: AreaLight, lamp: Rectangle, shape, p, n_shade, wo, sphere: Sphere | None,
                      lambertian: bool):
        """Radiance from the part of a rectangle lamp the points see (sphere: the one shape that
        may hide some of it), and which points it could integrate."""
        frame = shading_frame(n_shade)
        Le = np.asarray(light.radiance, dtype=float)
        facing = dot_rows(n_shade, wo) > 0  # seen from behind, a one-sided BRDF reflects nothing
        if lambertian:
            f = np.asarray(shape.bsdf.kd, dtype=float) / math.pi * Le
        else:
            wo_local = frame.to_local(wo)

            def f(wi: np.ndarray, i: np.ndarray) -> np.ndarray:
                return shape.bsdf.eval(wi, wo_local[i]) * Le

        q = rho = None
        if sphere is not None:
            q = np.broadcast_to(np.asarray(sphere.centre, dtype=float), p.shape)
            rho = np.full(p.shape[0], float(sphere.radius))
        value, error, done, met = visible_lamp_integral(lamp, p, frame, f, q, rho, self.emitter_tolerance)
        value = np.where(facing[:, None], value, 0.0)
        counts = self.emitter_points
        counts["fitted"] += int(np.count_nonzero(done & met))
        unmet = done & ~met & facing
        counts["unmet"] += int(np.count_nonzero(done & ~met))
        if unmet.any():  # the worst relative estimate among them (at most 1: the radiance itself)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.where(error[unmet] > 0, error[unmet] / np.abs(value[unmet]), 0.0)
            worst = float(np.nanmax(np.minimum(np.nan_to_num(rel, nan=1.0, posinf=1.0), 1.0)))
            counts["unmet_worst_relative"] = max(counts.get("unmet_worst_relative", 0.0), worst)
        return value, done

    def _may_shadow(self, light: AreaLight, shape, p: np.ndarray) -> np.ndarray:
        """(P,) True where some shape may stand between p and a point of the light's emitter
        (:meth:`_shadowing`)."""
        return self._shadowing(light, shape, p).any(axis=1)

    def _shadowing(self, light: AreaLight, shape, p: np.ndarray) -> np.ndarray:
        """(P, S) True where shape s may stand between p and a point of the light's emitter.

        Conservative tests per other shape (the receiver itself is convex or planar, so it hides
        nothing of what its front side sees, unless it is a mesh; the emitter hides nothing of its
        own front): a sphere (or the bounding sphere of a disk, a rectangle or a mesh) cannot when
        it lies outside the cone from p around the emitter's bounding sphere, or wholly beyond the
        emitter; a rectangle or disk cannot either when p and the whole emitter lie on one side of
        its plane (the test that frees a floor)."""
        em = self.scene.shape(light.shape)
        c_e, r_e, pts = _bounds(em)
        dt = np.float64  # the tests in float64 whatever the working precision (a cone's arccos)
        p = np.asarray(p, dtype=dt)
        may = np.zeros((p.shape[0], len(self.shapes)), dtype=bool)
        eps = self.margins[0] * (1.0 + float(np.max(np.abs(p))) if p.size else 1.0)
        def cone(q: np.ndarray, rho: float) -> np.ndarray:
            """Where a sphere (q, rho) may cut the cone from p around the emitter's bounding sphere."""
            to_e = np.asarray(c_e, dtype=dt) - p
            d_e = norm_rows(to_e)
            v = np.asarray(q, dtype=dt) - p
            d_q = norm_rows(v)
            near = (d_e <= r_e * (1 + 1e-9)) | (d_q <= rho * (1 + 1e-9))
            safe_e = np.where(near, 1.0, d_e)
            safe_q = np.where(near, 1.0, d_q)
            alpha = np.arcsin(np.clip(r_e / safe_e, 0.0, 1.0))
            beta = np.arcsin(np.clip(rho / safe_q, 0.0, 1.0))
            theta = np.arccos(np.clip(dot_rows(v, to_e) / (safe_q * safe_e), -1.0, 1.0))
            return near | ((theta <= alpha + beta + 1e-9) & (d_q - rho < d_e + r_e))

        for j, s in enumerate(self.shapes):
            # the receiver by name: a probe's is a white stand-in of the same shape (a copy, not this object)
            if s.name == light.shape or (s.name == shape.name and not isinstance(s, Mesh)):
                continue
            if isinstance(s, (Rectangle, Disk)):
                m = np.asarray(s.normal, dtype=dt)
                o = np.asarray(s.centre, dtype=dt)
                sp = (p - o) @ m
                se = (pts - o) @ m
                if isinstance(em, Disk):
                    spread = em.radius * math.sqrt(max(0.0, 1.0 - float(np.dot(em.normal, s.normal)) ** 2))
                    lo, hi = float(se.min()) - spread, float(se.max()) + spread
                elif isinstance(em, Sphere):  # the sphere's extent along m, whatever m's direction
                    lo, hi = float(se.mean()) - r_e, float(se.mean()) + r_e
                else:
                    lo, hi = float(se.min()), float(se.max())
                apart = ((sp > eps) & (lo >= -eps)) | ((sp < -eps) & (hi <= eps))
                may[:, j] = ~apart & cone(*_bounding_sphere(s))
            else:
                may[:, j] = cone(*_bounding_sphere(s))
        return may

    def _area_quadrature(self, light: AreaLight, shape, p, n_shade, n_geo, wo, shadows: bool) -> np.ndarray:
        """The emitter quadrature of :meth:`_area` (shadow rays to every node when ``shadows``)."""
        dt = self.dtype
        y, ny, wt = self._area_nodes(light)
        emitter = next(i for i, s in enumerate(self.shapes) if s.name == light.shape)

        frame = shading_frame(n_shade, dt)
        wo_local = frame.to_local(wo)
        out = np.zeros(p.shape, dtype=dt)
        Le = as_float_array(light.radiance, dt)
        for j in range(y.shape[0]):
            dvec = y[j] - p
            r2 = dot_rows(dvec, dvec)
            r = np.sqrt(r2)
            wi = dvec / r[:, None]
            cos_e = -dot_rows(wi, ny[j])
            cos_r = dot_rows(wi, n_shade)
            g = np.where((cos_e > 0) & (cos_r > 0), cos_e * cos_r / r2, 0.0) * wt[j]
            if shadows:
                # float32: the lifted origin reaches the emitter's plane up to lift / cos_e early,
                # beyond any tolerance; a convex emitter cannot hide its own front-facing node
                vis = self.visible(p, n_geo, wi, r * (1 - 1e-7), skip=None if self.wide else emitter)
                g = g * vis
            if not g.any():
                continue
            f = shape.bsdf.eval(frame.to_local(wi), wo_local) if self.wide else \
                shape.bsdf.eval(frame.to_local(wi), wo_local, dtype=dt)
            if self.wide:
                out += f * g[:, None]
            else:
                with np.errstate(over="ignore"):
                    out = np.where((f >= self._big) & (g[:, None] > 0), self._big, np.minimum(out + f * g[:, None], self._big))
        return out * Le if self.wide else self._times_radiance(out, light)

    def shade(self, hits: _Hits, d: np.ndarray, camera: Camera | None = None,
              shadow_bits: np.ndarray | None = None) -> np.ndarray:
        """Radiance along rays with the given hits (no fog); ``shadow_bits`` as in :meth:`_direct`."""
        L = np.zeros(hits.p.shape, dtype=self.dtype)
        wo = -d
        for k, s in enumerate(self.shapes):
            sel = np.nonzero(hits.shape == k)[0]
            if sel.size == 0:
                continue
            p, n_geo, w = hits.p[sel], hits.n_geo[sel], wo[sel]
            front = dot_rows(n_geo, w) > 0
            if isinstance(s, Mesh) and s.shading == "gouraud":
                Lv = self._gouraud_vertices(s, camera)
                f = s.mesh.faces[hits.tri[sel]]
                b1, b2 = hits.b1[sel], hits.b2[sel]
                Ls = (1 - b1 - b2)[:, None] * Lv[f[:, 0]] + b1[:, None] * Lv[f[:, 1]] + b2[:, None] * Lv[f[:, 2]]
            else:
                if isinstance(s, Mesh) and s.shading == "phong":
                    f = s.mesh.faces[hits.tri[sel]]
                    vn = self._mesh_array(k, "vertex_normals")
                    b1, b2 = hits.b1[sel], hits.b2[sel]
                    n_shade = _norm((1 - b1 - b2)[:, None] * vn[f[:, 0]] + b1[:, None] * vn[f[:, 1]] + b2[:, None] * vn[f[:, 2]])
                else:
                    n_shade = n_geo
                bits = None if shadow_bits is None else np.zeros(sel.size, dtype=np.int64)
                Ls = self._direct(s, p, n_shade, n_geo, w, bits)
                if bits is not None:
                    shadow_bits[sel] = bits
            if s.name in self.emitters:
                if self.wide:
                    Ls = Ls + np.asarray(self.emitters[s.name].radiance)
                else:
                    with np.errstate(over="ignore"):
                        Ls = np.minimum(Ls + self._times_radiance(np.ones_like(Ls), self.emitters[s.name]), self._big)
            L[sel] = np.where(front[:, None], Ls, 0.0)
        return L

    def _gouraud_vertices(self, shape: Mesh, camera: Camera | None) -> np.ndarray:
        """Radiance at the mesh's vertices (vertex normals), towards the camera origin."""
        # keyed by the lamp integrals' tolerance too: a render to a tolerance lights the vertices
        # its own way (and counts them in emitter_points)
        key = (shape.name, None if camera is None else camera.origin, self.emitter_tolerance)
        cache = self.__dict__.setdefault("_gouraud_cache", {})
        if key not in cache:
            k = next(i for i, s in enumerate(self.shapes) if s is shape)
            v = self._mesh_array(k, "vertices")
            vn = self._mesh_array(k, "vertex_normals")
            if camera is None:
                wo = vn
            else:
                wo = _norm(np.asarray(camera.origin, dtype=self.dtype) - v)
            cache[key] = self._direct(shape, v, vn, vn, wo)
        return cache[key]

    # -- products --------------------------------------------------------------------------
    def _surface_key(self, hits: _Hits) -> np.ndarray:
        """An id per ray that changes across geometric discontinuities of the image."""
        key = hits.shape.astype(np.int64) << 32
        for k, s in enumerate(self.shapes):
            if isinstance(s, Mesh) and s.shading == "flat":
                sel = hits.shape == k
                key[sel] += hits.tri[sel]
        return key

    def _radiance(self, o: np.ndarray, d: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        hits = self.intersect(np.ascontiguousarray(o), d)
        bits = np.zeros(o.shape[0], dtype=np.int64)
        L = self.shade(hits, d, camera, bits)
        if self.scene.fog is not None:
            L = self.scene.fog.apply(L, hits.t)
        if not self.wide and not self._saturated and bool(np.any(L >= self._big)):
            self._saturated = True  # a node at the largest float: its pixel's true value is beyond it
        key = self._surface_key(hits) ^ (bits * 1000003)
        if self.lit_keys:
            key ^= self._unlit_bits(hits) * LIT_KEY_MULTIPLIER
        return L, key

    lit_keys = False
    """When True, the surface keys also change where a delta light stops lighting the surface
    (its terminator, n.wi = 0 on the geometric normal, or the edge of a spot light's cone) and where
    a spot profile has a kink (Mitsuba's beam width): kinks of the radiance, which a render to a tolerance resolves like edges
    (:mod:`lightlab.render.tolerance` sets it for the duration of its render)."""

    def _unlit_bits(self, hits: _Hits) -> np.ndarray:
        """Bit k set where delta light k delivers nothing to the hit point, and from bit 31 on which
        side of a spot profile's kinks it lies (see :attr:`lit_keys`); hashed into the key apart
        from the shadow bits (:data:`LIT_KEY_MULTIPLIER`). Lights from the 31st on share a bit."""
        bits = np.zeros(hits.p.shape[0], dtype=np.int64)
        hit = np.nonzero(hits.shape >= 0)[0]
        if hit.size == 0:
            return bits
        p, n = hits.p[hit], hits.n_geo[hit]
        for k, light in enumerate(self.delta_lights):
            ill = self._illuminate(light, p)
            lit = np.any(ill.E_perp > 0, axis=-1) & (dot_rows(n, ill.wi) > 0)
            bits[hit] |= (~lit).astype(np.int64) << min(k, 30)
            kinks = getattr(getattr(light, "profile", None), "kinks_deg", ())
            if kinks:  # a spot profile's kinks inside its cone (Mitsuba's beam width)
                cos = -dot_rows(ill.wi, np.asarray(light.direction, dtype=self.dtype))
                zone = sum((cos < math.cos(math.radians(a))).astype(np.int64) for a in kinks)
                bits[hit] |= zone << (31 + 2 * min(k, 15))
        return bits

    def _render_tile(self, camera: Camera, spp: int | None, rows: slice, cols: slice
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Gauss-rule pixels of a tile, and the smallest and largest surface key of each pixel."""
        o, d, weights = primary_rays(camera, spp, rows, cols, dtype=self.dtype)
        k2 = weights.size
        L, key = self._radiance(o, d, camera)
        h, w = rows.stop - rows.start, cols.stop - cols.start
        tile = np.einsum("rcnk,n->rck", L.reshape(h, w, k2, 3), weights)
        key = key.reshape(h, w, k2)
        return tile, key.min(axis=2), key.max(axis=2), k2

    def _film_keys(self, camera: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Surface keys (shape, flat face, shadowed lights) through film points, without shading."""
        d = pixel_directions(camera, u.reshape(-1), v.reshape(-1), dtype=self.dtype)
        o = np.broadcast_to(np.asarray(camera.origin, dtype=self.dtype), d.shape).copy()
        hits = self.intersect(o, d)
        bits = np.zeros(o.shape[0], dtype=np.int64)
        if self.any_occluder and self.delta_lights:
            hit = np.nonzero(hits.shape >= 0)[0]
            for k, light in enumerate(self.delta_lights):
                p = hits.p[hit]
                ill = self._illuminate(light, p)
                # as in shading: the lit side of a one-sided surface only
                vis = self.visible(p, hits.n_geo[hit], ill.wi, ill.distance, _source(light))
                bits[hit] |= (vis < 0.5).astype(np.int64) << min(k, 62)
        key = self._surface_key(hits) ^ (bits * 1000003)
        if self.lit_keys:
            key ^= self._unlit_bits(hits) * LIT_KEY_MULTIPLIER
        return key.reshape(u.shape)

    def _film_radiance(self, camera: Camera, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Radiance and surface keys through film points (u, v in [0, 1], any shape)."""
        d = pixel_directions(camera, u.reshape(-1), v.reshape(-1), dtype=self.dtype)
        o = np.broadcast_to(np.asarray(camera.origin, dtype=self.dtype), d.shape)
        L, key = self._radiance(o, d, camera)
        return L.reshape(*u.shape, 3), key.reshape(u.shape)

    def _refine(self, camera: Camera, img: np.ndarray, rough: np.ndarray, n: int) -> None:
        """Integrate the rough pixels of img over their footprint, edges resolved exactly
        (:meth:`refine_pixels`); a pixel whose corner grid sees one surface keeps img's value."""
        rr, cc = np.nonzero(rough)
        value, uniform = self.refine_pixels(camera, rr, cc, n)
        img[rr[~uniform], cc[~uniform]] = value[~uniform]

    def refine_pixels(self, camera: Camera, rr: np.ndarray, cc: np.ndarray, n: int,
                      bisections: int = EDGE_BISECTIONS, size: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Footprint integrals of pixels (rows rr, columns cc) with their edges resolved.

        With ``size`` (P,), the squares of that side (in pixels) whose top-left corners are at
        film-pixel coordinates (rr, cc), any fractions: the cells of a pixel's adaptive subdivision.

        Returns the (P, 3) values and a (P,) mask of the pixels whose (n+1)^2 corner grid sees one
        surface only (their value is then the grid's trapezoid rule, and a Gauss rule does better).

        Each pixel is cut into n x n cells and traced at the cells' corners (a pixel whose corners
        all see one surface keeps its Gauss value). A cell whose corners
        see one surface takes the mean of its corner radiances (trapezoid rule). A cell crossed
        by one discontinuity (two of its sides join corners that see different surfaces) has the
        crossing points located by bisection along those sides (``bisections`` steps); the
        straight segment between them splits the cell into two polygons whose areas weight the
        radiance at their centroids (exact where the radiance is linear over the polygon). For a
        straight edge this coverage is exact to 2^-steps; a curved one errs by its sagitta,
        (cell size)^2 / (8 radius). Any other mixed cell (a corner
        of a shape, three surfaces) is resampled by an EDGE_SUBSUBPIXELS^2 midpoint grid.
        """
        W, H = camera.width, camera.height
        values = np.zeros((rr.size, 3), dtype=self.dtype)
        uniforms = np.zeros(rr.size, dtype=bool)
        dt = self.dtype
        g = (np.arange(n + 1) / n).astype(dt, copy=False)
        # meshes: a few neighbouring pixels at a time (narrow cones cull triangles); else as many
        # as keep a pass near RAYS_PER_PASS corner rays, so the bisections are few large passes
        per_group = EDGE_GROUP if any(isinstance(s, Mesh) for s in self.shapes) else RAYS_PER_PASS
        group = max(1, min(per_group, 65536 // ((n + 1) ** 2)))
        sizes = np.ones(rr.size, dtype=dt) if size is None else np.asarray(size).astype(dt)
        for i0 in range(0, rr.size, group):
            r = rr[i0:i0 + group].astype(dt)
            c = cc[i0:i0 + group].astype(dt)
            sz = sizes[i0:i0 + group]
            # corners (P, n+1, n+1): index [p, j (v), i (u)]
            u = (c[:, None, None] + sz[:, None, None] * g[None, None, :]) / W + 0.0 * g[None, :, None]
            v = (r[:, None, None] + sz[:, None, None] * g[None, :, None]) / H + 0.0 * g[None, None, :]
            Lc, kc = self._film_radiance(camera, u, v)
            # a pixel whose corner grid sees one surface only keeps its Gauss value (more accurate)
            uniform = np.all(kc.reshape(len(r), -1) == kc.reshape(len(r), -1)[:, :1], axis=1)
            # cell corners in walk order 00, 10, 11, 01 (u right, v down)
            K = np.stack([kc[:, :-1, :-1], kc[:, :-1, 1:], kc[:, 1:, 1:], kc[:, 1:, :-1]], axis=-1)
            Lk = np.stack([Lc[:, :-1, :-1], Lc[:, :-1, 1:], Lc[:, 1:, 1:], Lc[:, 1:, :-1]], axis=-2)
            cell = Lk.mean(axis=-2)  # (P, n, n, 3): trapezoid value
            cross = K != np.roll(K, -1, axis=-1)  # side s joins corner s and s+1
            ncross = cross.sum(axis=-1)
            mixed = ncross > 0
            split = mixed & (ncross == 2)
            other = mixed & ~split
            if split.any():
                cell[split] = self._split_cells(camera, r, c, n, np.nonzero(split), K[split], Lk[split], cross[split],
                                                bisections, sz)
            if other.any():
                m = EDGE_SUBSUBPIXELS
                p, j, i = np.nonzero(other)
                gm = ((np.arange(m) + 0.5) / m).astype(dt, copy=False)
                gu, gv = np.meshgrid(gm, gm, indexing="xy")
                fi, fj = (i, j) if self.wide else (i.astype(dt), j.astype(dt))  # int + float32 -> float64
                uu = (c[p][:, None] + sz[p][:, None] * (fi[:, None] + gu.ravel()[None, :]) / n) / W
                vv = (r[p][:, None] + sz[p][:, None] * (fj[:, None] + gv.ravel()[None, :]) / n) / H
                Lm, _ = self._film_radiance(camera, uu, vv)
                cell[p, j, i] = Lm.mean(axis=1)
            values[i0:i0 + group] = cell.reshape(len(r), n * n, 3).mean(axis=1)
            uniforms[i0:i0 + group] = uniform
        return values, uniforms

    def _split_cells(self, camera: Camera, r: np.ndarray, c: np.ndarray, n: int, where: tuple,
                     K: np.ndarray, Lk: np.ndarray, cross: np.ndarray, bisections: int = EDGE_BISECTIONS,
                     size: np.ndarray | None = None) -> np.ndarray:
        """Values of cells split by one straight discontinuity (see :meth:`refine_pixels`)."""
        p, j, i = where
        sz = np.ones(r.size, dtype=self.dtype) if size is None else size
        W, H = camera.width, camera.height
        dt = self.dtype
        if not self.wide:  # integer + float32 arrays would promote to float64
            i, j = i.astype(dt), j.astype(dt)
        corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], dtype=dt)  # (du, dv) in the cell
        sides = np.nonzero(cross)  # (cell index, side) pairs, two per cell
        cell_of = sides[0]
        side = sides[1]
        a = corners[side].copy()
        b = corners[(side + 1) % 4].copy()
        ka = K[cell_of, side]
        for _ in range(bisections):
            mid = 0.5 * (a + b)
            uu = (c[p[cell_of]] + sz[p[cell_of]] * (i[cell_of] + mid[:, 0]) / n) / W
            vv = (r[p[cell_of]] + sz[p[cell_of]] * (j[cell_of] + mid[:, 1]) / n) / H
            km = self._film_keys(camera, uu, vv)
            same = km == ka
            a = np.where(same[:, None], mid, a)
            b = np.where(same[:, None], b, mid)
        x = 0.5 * (a + b)  # crossing points, two per cell, in side order
        # a crossing within the bisection's resolution of a corner is that corner (an edge that runs
        # through a cell corner leaves no sliver)
        eps = 2.0 ** (1 - bisections)
        x = np.where(x < eps, 0.0, np.where(x > 1.0 - eps, 1.0, x))
        x = x.reshape(-1, 2, 2)
        s = side.reshape(-1, 2)
        area_a, cen, on_a = _split_polygons(x, s, dt)
        # each polygon's radiance at its centroid (exact for radiance linear over it), unless the
        # centroid sees another surface (a curved edge): then the mean of the polygon's corners
        cu = (c[p][:, None] + sz[p][:, None] * (i[:, None] + cen[..., 0]) / n) / W
        cv = (r[p][:, None] + sz[p][:, None] * (j[:, None] + cen[..., 1]) / n) / H
        Lcen, kcen = self._film_radiance(camera, cu, cv)
        ka_cell = K[:, 0]  # corner 0 always lies on polygon a's side
        kb_cell = np.take_along_axis(K, ((s[:, 0] + 1) % 4)[:, None], axis=1)[:, 0]
        mean_a = np.einsum("qk,qkc->qc", on_a.astype(dt), Lk) / on_a.sum(axis=1)[:, None].astype(dt)
        mean_b = np.einsum("qk,qkc->qc", (~on_a).astype(dt), Lk) / (~on_a).sum(axis=1)[:, None].astype(dt)
        La = np.where((kcen[:, 0] == ka_cell)[:, None], Lcen[:, 0], mean_a)
        Lb = np.where((kcen[:, 1] == kb_cell)[:, None], Lcen[:, 1], mean_b)
        out = area_a[:, None] * La + (1.0 - area_a)[:, None] * Lb
        return out

    def film_radiance(self, camera: Camera, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Radiance (..., 3) and surface keys (...) through film points u, v in [0, 1] (any shape):
        the key changes across every discontinuity the renderer knows (shape, flat face, shadow of
        a delta light)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self._film_radiance(camera, u, v)

    def render(self, camera: Camera | None = None, spp: int | None = None,
               progress: Progress | None = None, edge_subpixels: int = EDGE_SUBPIXELS,
               tolerance: float | None = None) -> Image:
        """Render one camera's radiance image.

        Each pixel is the average radiance over its footprint: a ``k x k`` Gauss-Legendre rule
        (``k = ceil(sqrt(spp))``), and, for pixels whose footprint holds a discontinuity, an
        ``edge_subpixels x edge_subpixels`` midpoint grid instead. A pixel holds one when its nodes
        see different shapes, different faces of a flat-shaded mesh or different sets of shadowed
        lights, or when a neighbouring pixel's nodes see something its own do not.

        Parameters
        ----------
        camera
            One of the scene's cameras (default: the first).
        spp
            Footprint samples per pixel (default: the camera's).
        progress
            Called as ``progress(rows_done, rows_total)``.
        edge_subpixels
            Sub-pixels per axis for discontinuous pixels; 0 turns the refinement off.
        tolerance
            Instead of ``spp``: render until the image's estimated relative L2 error is at most
            this (:func:`lightlab.render.tolerance.render_to_tolerance`); the image then carries
            the per-pixel ``error`` estimate and the ``tolerance`` figures, and ``progress`` is
            called as ``progress(pixels_within_their_share, pixels)``.
        """
        if camera is None:
            if not self.scene.cameras:
                raise ValueError(f"scene {self.scene.name!r} has no camera")
            camera = self.scene.cameras[0]
        start = time.perf_counter()
        error = stats = None
        # sums of values near the largest float overflow to inf: silenced here, capped below
        with np.errstate(over="ignore", invalid="ignore"):
            if tolerance is None:
                img, k2 = self._render_image(camera, spp, progress, edge_subpixels)
            else:
                self._saturated = False
                img, error, stats = render_to_tolerance(self, camera, tolerance, progress)
                k2 = round(stats["nodes_per_pixel"])
        # a radiance beyond the precision's range (an inf from a sum of saturated values, or their
        # difference) is capped at its largest float and flagged: never inf or NaN
        img = np.minimum(np.where(np.isnan(img), self._big, img), self._big).astype(self.dtype, copy=False)
        overflow = self.inputs_out_of_range or self._saturated or bool(np.any(img >= self._big))
        return Image(camera.name, img, int(k2 or 0), time.perf_counter() - start, self.dtype.name, overflow,
                     error, stats)

    def _render_image(self, camera: Camera, spp: int | None, progress: Progress | None,
                      edge_subpixels: int) -> tuple[np.ndarray, int]:
        self._saturated = False
        img = np.zeros((camera.height, camera.width, 3), dtype=self.dtype)
        kmin = np.zeros((camera.height, camera.width), dtype=np.int64)
        kmax = np.zeros_like(kmin)
        k2 = 0
        tile_rows, tile_cols = self._tile(camera, spp)
        for r0 in range(0, camera.height, tile_rows):
            rows = slice(r0, min(r0 + tile_rows, camera.height))
            for c0 in range(0, camera.width, tile_cols):
                cols = slice(c0, min(c0 + tile_cols, camera.width))
                img[rows, cols], kmin[rows, cols], kmax[rows, cols], k2 = self._render_tile(camera, spp, rows, cols)
            if progress:
                progress(rows.stop, camera.height)
        if edge_subpixels and k2 > 1:
            self._refine(camera, img, discontinuous_pixels(kmin, kmax), edge_subpixels)
        return img, k2

    def _tile(self, camera: Camera, spp: int | None) -> tuple[int, int]:
        """Rows and columns of pixels traced at once: :data:`TILE` with meshes, else whole rows
        up to :data:`RAYS_PER_PASS` footprint nodes."""
        if any(isinstance(s, Mesh) for s in self.shapes):
            return TILE
        k = max(1, math.ceil(math.sqrt(camera.spp if spp is None else spp) - 1e-9))
        return max(1, RAYS_PER_PASS // (camera.width * k * k)), camera.width

    def probes(self) -> list[ProbeResult]:
        """Irradiance E and outgoing radiance L at every probe of the scene; how their area lights
        were integrated is kept in :attr:`probe_emitter_points` (the share of
        :attr:`emitter_points` this call added)."""
        before = dict(self.emitter_points)
        # sums near the largest float overflow to inf in float32: silenced, capped and flagged below
        with np.errstate(over="ignore", invalid="ignore"):
            out = self._probes()
        self.probe_emitter_points = {k: self.emitter_points[k] - before.get(k, 0)
                                     for k in ("exact", "fitted", "unmet", "fixed")}
        return out

    probe_emitter_points: dict | None = None
    """The :attr:`emitter_points` of the last :meth:`probes` alone (None before it ran)."""

    def _probes(self) -> list[ProbeResult]:
        out = []
        dt = self.dtype
        for pr in self.scene.probes:
            s = self.scene.shape(pr.shape)
            p = np.asarray([pr.position], dtype=dt)
            n = np.asarray([pr.normal], dtype=dt)
            wo = np.asarray([pr.view], dtype=dt)
            # irradiance: what a white Lambertian surface (kd = 1) would reflect, times pi
            white = Lambert(kd=1.0)
            E = np.zeros(3, dtype=dt)
            for light in self.delta_lights:
                ill = self._illuminate(light, p)
                vis = self.visible(p, n, ill.wi, ill.distance)
                cos = max(float(np.dot(n[0], ill.wi[0])), 0.0)
                E = E + ill.E_perp[0] * cos * vis[0]
            if self.ambient is not None:
                E = E + as_float_array(self.ambient.irradiance, dt)
            for light in self.scene.area_lights:
                if light.shape == s.name:
                    continue
                if self.any_occluder:
                    E = E + math.pi * self._area(light, type(s)(s.name, white, **_geometry(s)), p, n, n, n)[0]
                else:
                    E = E + self._area_closed_form(light, p, n)[0]
            L = self._direct(s, p, n, n, wo)[0]
            if s.name in self.emitters:
                L = L + as_float_array(self.emitters[s.name].radiance, dt)
            if not self.wide:
                E, L = np.minimum(E, self._big), np.minimum(L, self._big)
            overflow = self.inputs_out_of_range or bool(np.any(E >= self._big) or np.any(L >= self._big))
            out.append(ProbeResult(pr.name, pr.position, pr.normal, pr.view, E, L, overflow))
        return out


def _out_of_range(scene: Scene, dtype: np.dtype) -> bool:
    """Whether a nonzero number of the scene (lights, shapes, BRDFs, meshes, fog, cameras) lies
    beyond ``dtype``'s largest float or below its smallest subnormal (it would enter as that
    largest float, or as 0)."""
    info = np.finfo(dtype)
    big, small = float(info.max), float(info.smallest_subnormal) / 2

    def bad(x) -> bool:
        if isinstance(x, (bool, str, type(None))):
            return False
        if isinstance(x, (int, float, np.floating, np.integer)):
            a = abs(float(x))
            return a > big or 0.0 < a < small
        if isinstance(x, np.ndarray):
            if x.dtype.kind not in "fi" or x.size == 0:
                return False
            a = np.abs(x.astype(np.float64))
            return bool(np.any(a > big) or np.any((a > 0) & (a < small)))
        if isinstance(x, (tuple, list)):
            return any(bad(v) for v in x)
        if hasattr(x, "__dataclass_fields__"):
            return any(bad(getattr(x, f)) for f in x.__dataclass_fields__ if f not in ("raw", "path", "content_hash"))
        for name in ("vertices", "vertex_normals"):  # a TriangleMesh
            if hasattr(x, name):
                return bad(np.asarray(getattr(x, name)))
        return False

    return any(bad(part) for part in (scene.lights, scene.shapes, scene.fog, scene.clamp, scene.cameras))


def _polygon_indices(s0: int, s1: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Vertices of the two parts of a unit cell cut across sides s0 < s1, as indices into
    (corner 0, 1, 2, 3, crossing on s0, crossing on s1), padded to 6 by repeating the last one
    (a repeated vertex adds nothing to the shoelace sums): part a holds corner 0."""
    a = tuple(range(s0 + 1)) + (4, 5) + tuple(range(s1 + 1, 4))
    b = (4,) + tuple(range(s0 + 1, s1 + 1)) + (5,)
    return a + (a[-1],) * (6 - len(a)), b + (b[-1],) * (6 - len(b))


_POLYGONS = {(s0, s1): _polygon_indices(s0, s1) for s0 in range(4) for s1 in range(s0 + 1, 4)}


def _split_polygons(x: np.ndarray, s: np.ndarray, dt: np.dtype) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area of part a, the centroids of parts a and b (cell-local) and which corners lie on a's
    side, for Q cells cut by the segment between crossings x (Q, 2, 2) on sides s (Q, 2).

    The shoelace formulas over every cell at once; a part of zero area (an edge along a side) has
    the cell's centre as its centroid (its weight is 0)."""
    q = s.shape[0]
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], dtype=dt)
    pts = np.concatenate([np.broadcast_to(corners, (q, 4, 2)), x], axis=1)  # (Q, 6, 2)
    ia = np.empty((q, 6), dtype=np.int64)
    ib = np.empty((q, 6), dtype=np.int64)
    for (s0, s1), (a, b) in _POLYGONS.items():
        m = (s[:, 0] == s0) & (s[:, 1] == s1)
        ia[m], ib[m] = a, b
    area_a = np.empty(q, dtype=dt)
    cen = np.empty((q, 2, 2), dtype=dt)
    for part, idx in enumerate((ia, ib)):
        v = np.take_along_axis(pts, idx[:, :, None], axis=1)
        vx, vy = v[..., 0], v[..., 1]
        nx, ny = np.roll(vx, -1, axis=1), np.roll(vy, -1, axis=1)
        crossp = vx * ny - nx * vy
        area = 0.5 * crossp.sum(axis=1)
        flat = np.abs(area) < 1e-15
        safe = np.where(flat, 1.0, 6.0 * area)
        cen[:, part, 0] = np.where(flat, 0.5, ((vx + nx) * crossp).sum(axis=1) / safe)
        cen[:, part, 1] = np.where(flat, 0.5, ((vy + ny) * crossp).sum(axis=1) / safe)
        if part == 0:
            area_a = np.where(flat, 0.0, np.abs(area)).astype(dt, copy=False)
    k = np.arange(4)
    on_a = (k[None, :] <= s[:, :1]) | (k[None, :] > s[:, 1:])
    return area_a, cen, on_a


def _bounds(s) -> tuple[np.ndarray, float, np.ndarray]:
    """An emitter's bounding sphere (centre, radius) and its extreme points for plane-side tests
    (a rectangle's corners; a disk's or a sphere's centre, the caller adding the rim's or the
    radius' reach along the plane's normal)."""
    c = np.asarray(s.centre, dtype=float)
    if isinstance(s, Rectangle):
        pts = s.corners()
        return c, float(np.max(np.linalg.norm(pts - c, axis=1))), pts
    if isinstance(s, Disk):
        return c, float(s.radius), c[None, :]
    return c, float(s.radius), c[None, :]  # a sphere: the caller adds its radius along the normal


def _bounding_sphere(s) -> tuple[np.ndarray, float]:
    """A sphere's own centre and radius; a disk's centre and radius; a rectangle's centre and half
    diagonal; a mesh's: its vertices' centroid and farthest vertex."""
    if isinstance(s, (Sphere, Disk)):
        return np.asarray(s.centre, dtype=float), float(s.radius) * (1 + 1e-9)
    if isinstance(s, Rectangle):
        return np.asarray(s.centre, dtype=float), 0.5 * math.hypot(*s.size) * (1 + 1e-9)
    v = np.asarray(s.mesh.vertices, dtype=float)
    c = v.mean(axis=0)
    return c, float(np.max(np.linalg.norm(v - c, axis=1))) * (1 + 1e-9)


def _source(light) -> np.ndarray | None:
    position = getattr(light, "position", None)
    return None if position is None else np.asarray(position, dtype=float)


def _geometry(s) -> dict:
    return {k: v for k, v in s.__dict__.items() if k not in ("name", "bsdf")}


def render(scene: Scene, camera: Camera | None = None, spp: int | None = None,
           progress: Progress | None = None, dtype=np.float64) -> Image:
    """Render a scene's camera (see :meth:`Renderer.render`) in ``dtype`` (np.float64 or np.float32)."""
    return Renderer(scene, dtype).render(camera, spp, progress)


def probe(scene: Scene, dtype=np.float64) -> list[ProbeResult]:
    """Evaluate a scene's probes (see :meth:`Renderer.probes`) in ``dtype`` (np.float64 or np.float32)."""
    return Renderer(scene, dtype).probes()
