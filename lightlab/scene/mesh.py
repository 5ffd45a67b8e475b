"""
Triangle meshes
===============

Indexed triangle meshes in float64: a validated value type, two sphere generators, OBJ and PLY
loaders, and writers that also hand meshes to Mitsuba's ``obj`` and ``ply`` shape plugins.
Lengths are in metres (the scene's unit); areas in m^2, volumes in m^3.

- :class:`TriangleMesh`, :data:`MAX_FACES`
- :func:`uv_sphere`, :func:`icosphere`
- :func:`load_obj`, :func:`load_ply`, :func:`load_mesh`
- :func:`write_obj`, :func:`write_ply`

Conventions: faces are counter-clockwise seen from outside, so the right-hand rule
``(v1 - v0) x (v2 - v0)`` gives the outward normal (as in OBJ, PLY, Mitsuba and pbrt). Every
problem with a mesh (a file or generator arguments) is a :class:`~lightlab.errors.LightlabError`
whose one line names the file (or generator) and the problem.

References
----------
- Wavefront OBJ: "Appendix B1. Object Files (.obj)", Advanced Visualizer manual, Wavefront
  Technologies; https://paulbourke.net/dataformats/obj/
- PLY: G. Turk, "The PLY Polygon File Format", 1994; https://paulbourke.net/dataformats/ply/
- Vertex-normal weighting: G. Thürrner, C. A. Wüthrich, "Computing Vertex Normals from Polygonal
  Facets", Journal of Graphics Tools 3(1), 1998 (angle weighting); N. Max, "Weights for Computing
  Vertex Normals from Facet Normals", Journal of Graphics Tools 4(2), 1999 (compares weightings;
  lightlab uses area weighting, the plain sum of the facets' cross products).
- The regular icosahedron: its 12 vertices are the cyclic permutations of (0, +-1, +-phi),
  phi = (1 + sqrt 5) / 2.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically

__all__ = [
    "TriangleMesh",
    "MAX_FACES",
    "uv_sphere",
    "icosphere",
    "load_obj",
    "load_ply",
    "load_mesh",
    "write_obj",
    "write_ply",
]

MAX_FACES = 10_000_000
"""Largest number of triangles accepted (after fan triangulation): about 1.5 GB of float64 data."""

_DEGENERATE_SINE = 64 * np.finfo(np.float64).eps
"""A face whose two edges at v0 meet at |sin| below this is degenerate (collinear or repeated)."""


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """An indexed triangle mesh, validated on construction; its arrays are read-only.

    Parameters
    ----------
    vertices
        (V, 3) positions in m, finite; converted to float64.
    faces
        (F, 3) vertex indices (0-based) of counter-clockwise triangles (outward normal by the
        right-hand rule); converted to int64. 1 <= F <= :data:`MAX_FACES`; no face may be
        degenerate (zero area: repeated or collinear vertices).
    vertex_normals
        (V, 3) shading normals, or None; finite and non-zero, stored normalised to unit length.
    source
        What the mesh came from (a file path or a generator), used in error messages.

    Raises
    ------
    LightlabError
        Any of the conditions above fails; the message starts with ``source``.

    Examples
    --------
    >>> tri = TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> tri.face_normals.tolist(), tri.face_areas.tolist(), len(tri)
    ([[0.0, 0.0, 1.0]], [0.5], 1)
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray | None = None
    source: str = "mesh"

    def __post_init__(self) -> None:
        src = self.source
        try:
            v = np.array(self.vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise LightlabError(f"{src}: vertices must be numbers: {exc}") from None
        if v.ndim != 2 or v.shape[1] != 3:
            raise LightlabError(f"{src}: vertices must have shape (V, 3), got {v.shape}")
        f_in = np.asarray(self.faces)
        if f_in.size == 0:
            raise LightlabError(f"{src}: mesh has no faces")
        if f_in.ndim != 2 or f_in.shape[1] != 3:
            raise LightlabError(f"{src}: faces must have shape (F, 3), got {f_in.shape}")
        try:
            integral = np.issubdtype(f_in.dtype, np.integer) or bool(np.all(np.mod(f_in, 1) == 0))
        except TypeError:
            integral = False
        if not integral:
            raise LightlabError(f"{src}: face indices must be integers")
        f = f_in.astype(np.int64)
        if len(f) > MAX_FACES:
            raise LightlabError(f"{src}: {len(f)} faces, more than the limit of {MAX_FACES}")
        bad_v = ~np.all(np.isfinite(v), axis=1)
        if bad_v.any():
            i = int(np.argmax(bad_v))
            raise LightlabError(f"{src}: vertex {i} is not finite ({int(bad_v.sum())} such vertices)")
        bad_f = np.any((f < 0) | (f >= len(v)), axis=1)
        if bad_f.any():
            i = int(np.argmax(bad_f))
            raise LightlabError(
                f"{src}: face {i} has vertex index {f[i].tolist()} out of range 0..{len(v) - 1}"
            )
        e1 = v[f[:, 1]] - v[f[:, 0]]
        e2 = v[f[:, 2]] - v[f[:, 0]]
        cross = np.cross(e1, e2)
        norm = np.linalg.norm(cross, axis=1)
        lengths = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
        degenerate = ~(norm > _DEGENERATE_SINE * lengths) | ~np.isfinite(norm)
        if degenerate.any():
            i = int(np.argmax(degenerate))
            raise LightlabError(
                f"{src}: {int(degenerate.sum())} degenerate (zero-area) faces, the first is face {i} "
                f"with vertices {f[i].tolist()}"
            )
        n = None
        if self.vertex_normals is not None:
            try:
                n = np.array(self.vertex_normals, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise LightlabError(f"{src}: vertex normals must be numbers: {exc}") from None
            if n.shape != v.shape:
                raise LightlabError(f"{src}: vertex normals must have shape {v.shape}, got {n.shape}")
            n_len = np.linalg.norm(n, axis=1)
            bad_n = ~(np.isfinite(n_len) & (n_len > 0))
            if bad_n.any():
                i = int(np.argmax(bad_n))
                raise LightlabError(
                    f"{src}: vertex normal {i} is zero or not finite ({int(bad_n.sum())} such normals)"
                )
            n = _readonly(n / n_len[:, None])
        object.__setattr__(self, "vertices", _readonly(v))
        object.__setattr__(self, "faces", _readonly(f))
        object.__setattr__(self, "vertex_normals", n)
        object.__setattr__(self, "_cross", _readonly(cross))
        object.__setattr__(self, "_cross_norm", _readonly(norm))

    def __len__(self) -> int:
        """Number of triangles."""
        return len(self.faces)

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit geometric normals, ``normalize((v1 - v0) x (v2 - v0))`` (outward).

        Examples
        --------
        >>> TriangleMesh([[0, 0, 0], [0, 1, 0], [1, 0, 0]], [[0, 1, 2]]).face_normals.tolist()
        [[0.0, 0.0, -1.0]]
        """
        return self._face_normals

    @cached_property
    def _face_normals(self) -> np.ndarray:
        return _readonly(self._cross / self._cross_norm[:, None])

    @property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas in m^2, ``|(v1 - v0) x (v2 - v0)| / 2``.

        Examples
        --------
        >>> TriangleMesh([[0, 0, 0], [2, 0, 0], [0, 3, 0]], [[0, 1, 2]]).face_areas.tolist()
        [3.0]
        """
        return self._face_areas

    @cached_property
    def _face_areas(self) -> np.ndarray:
        return _readonly(0.5 * self._cross_norm)

    @property
    def surface_area(self) -> float:
        """Total area in m^2 (sum of the face areas).

        Examples
        --------
        >>> round(uv_sphere(radius=1.0, rings=64, segments=128).surface_area, 2)
        12.56
        """
        return float(np.sum(self.face_areas))

    @property
    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """A sphere containing every face: ``(centre (3,), radius)`` in m, for ray culling.

        The centre is the middle of the axis-aligned bounding box of the vertices that faces use,
        and the radius the exact largest distance from it to one of them: not the smallest
        enclosing sphere, but never larger than half the box diagonal. Callers culling rays add
        their own tolerance.

        Examples
        --------
        >>> c, r = uv_sphere(centre=(1, 2, 3), radius=0.5).bounding_sphere
        >>> c.round(12).tolist(), round(r, 12)
        ([1.0, 2.0, 3.0], 0.5)
        """
        return self._bounding_sphere

    @cached_property
    def _bounding_sphere(self) -> tuple[np.ndarray, float]:
        used = self.vertices[np.unique(self.faces)]
        centre = 0.5 * (used.min(axis=0) + used.max(axis=0))
        radius = float(np.max(np.linalg.norm(used - centre, axis=1)))
        return _readonly(centre), radius

    def with_vertex_normals(self) -> "TriangleMesh":
        """This mesh if it has vertex normals, else a copy with area-weighted ones.

        Each vertex gets the normalised sum of ``(v1 - v0) x (v2 - v0)`` over its faces, i.e. the
        face normals weighted by face area (not by angle). A vertex where that sum vanishes (two
        opposite faces) takes the normal of one of its faces; an unused vertex gets +z.

        Returns
        -------
        TriangleMesh
            A mesh with the same vertices and faces and ``vertex_normals`` set.

        Examples
        --------
        >>> quad = TriangleMesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
        >>> quad.with_vertex_normals().vertex_normals.tolist()
        [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
        """
        if self.vertex_normals is not None:
            return self
        nv = len(self.vertices)
        corners = self.faces.reshape(-1)
        weighted = np.repeat(self._cross, 3, axis=0)  # (3F, 3): the face's 2*area*normal per corner
        summed = np.stack([np.bincount(corners, weights=weighted[:, k], minlength=nv) for k in range(3)], axis=1)
        length = np.linalg.norm(summed, axis=1)
        fallback = np.tile([0.0, 0.0, 1.0], (nv, 1))
        fallback[corners] = np.repeat(self.face_normals, 3, axis=0)
        tiny = ~(length > 1e-12 * np.max(self._cross_norm))
        normals = np.where(tiny[:, None], fallback, summed / np.where(tiny, 1.0, length)[:, None])
        return TriangleMesh(self.vertices, self.faces, normals, source=self.source)

    def transformed(self, scale=1.0, translate=(0.0, 0.0, 0.0)) -> "TriangleMesh":
        """The mesh mapped by ``p -> scale * p + translate`` (normals follow).

        Parameters
        ----------
        scale
            Positive factor, scalar or per axis (3,), dimensionless. Vertex normals are mapped by
            the inverse transpose (divided by ``scale``) and renormalised.
        translate
            (3,) offset in m.

        Examples
        --------
        >>> m = uv_sphere(radius=1.0, rings=4, segments=4).transformed(2.0, (0, 0, 1))
        >>> round(m.bounding_sphere[1], 12), m.bounding_sphere[0].round(12).tolist()
        (2.0, [0.0, 0.0, 1.0])
        """
        s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
        t = np.broadcast_to(np.asarray(translate, dtype=np.float64), (3,))
        if not (np.all(np.isfinite(s)) and np.all(s > 0)):
            raise LightlabError(f"{self.source}: transform scale must be finite and > 0, got {s.tolist()}")
        if not np.all(np.isfinite(t)):
            raise LightlabError(f"{self.source}: transform translation must be finite, got {t.tolist()}")
        normals = None if self.vertex_normals is None else self.vertex_normals / s
        return TriangleMesh(self.vertices * s + t, self.faces, normals, source=self.source)


# --------------------------------------------------------------------------------------------
# Generators


def _sphere_arguments(name: str, centre, radius) -> tuple[np.ndarray, float]:
    c = np.asarray(centre, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise LightlabError(f"{name}: centre must be 3 finite numbers, got {np.asarray(centre).tolist()}")
    if not (np.isfinite(radius) and radius > 0):
        raise LightlabError(f"{name}: radius must be finite and > 0, got {radius}")
    return c, float(radius)


def uv_sphere(centre=(0.0, 0.0, 0.0), radius: float = 1.0, rings: int = 16, segments: int = 32) -> TriangleMesh:
    """A latitude-longitude tessellation of a sphere, inscribed in it, with outward faces.

    The poles (``centre +- radius z``) are single vertices; between them lie ``rings - 1``
    circles of latitude at polar angles ``theta_i = pi i / rings`` with ``segments`` vertices each
    at ``phi_j = 2 pi j / segments``. So V = (rings - 1) segments + 2 and
    F = 2 segments (rings - 1) (a triangle fan at each pole, two triangles per quad between).
    Vertex normals are the analytic ``(p - centre) / radius``.

    Parameters
    ----------
    centre
        (3,) centre in m.
    radius
        Radius in m, > 0.
    rings
        Number of latitude bands, >= 2.
    segments
        Number of longitude segments, >= 3.

    Returns
    -------
    TriangleMesh

    Examples
    --------
    >>> m = uv_sphere(rings=4, segments=6)
    >>> len(m.vertices), len(m.faces)
    (20, 36)
    """
    name = "uv_sphere"
    c, r = _sphere_arguments(name, centre, radius)
    if int(rings) != rings or rings < 2:
        raise LightlabError(f"{name}: rings must be an integer >= 2, got {rings}")
    if int(segments) != segments or segments < 3:
        raise LightlabError(f"{name}: segments must be an integer >= 3, got {segments}")
    rings, segments = int(rings), int(segments)
    if 2 * segments * (rings - 1) > MAX_FACES:
        raise LightlabError(f"{name}: {2 * segments * (rings - 1)} faces, more than the limit of {MAX_FACES}")
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2.0 * np.pi * np.arange(segments) / segments
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_dirs = np.stack(
        [st * np.cos(phi)[None, :], st * np.sin(phi)[None, :], np.broadcast_to(ct, (rings - 1, segments))], axis=-1
    ).reshape(-1, 3)
    dirs = np.concatenate([[[0.0, 0.0, 1.0]], ring_dirs, [[0.0, 0.0, -1.0]]])
    north, south = 0, len(dirs) - 1

    def ring(i: int) -> np.ndarray:  # vertex indices of latitude circle i (0-based)
        return 1 + i * segments + np.arange(segments)

    def nxt(idx: np.ndarray) -> np.ndarray:  # the next vertex east on the same circle
        return np.roll(idx, -1)

    blocks = [np.stack([np.full(segments, north), ring(0), nxt(ring(0))], axis=1)]
    for i in range(rings - 2):
        up, lo = ring(i), ring(i + 1)
        blocks.append(np.stack([up, lo, nxt(lo)], axis=1))
        blocks.append(np.stack([up, nxt(lo), nxt(up)], axis=1))
    last = ring(rings - 2)
    blocks.append(np.stack([last, np.full(segments, south), nxt(last)], axis=1))
    return TriangleMesh(c + r * dirs, np.concatenate(blocks), dirs, source=name)


def icosphere(centre=(0.0, 0.0, 0.0), radius: float = 1.0, subdivisions: int = 2) -> TriangleMesh:
    """A subdivided icosahedron inscribed in a sphere, with outward faces.

    Each subdivision splits every triangle into four at its edge midpoints, which are pushed out
    to the sphere. V = 10 * 4^n + 2, F = 20 * 4^n for n subdivisions; vertex normals are the
    analytic ``(p - centre) / radius``. Triangles are more uniform than a UV sphere's.

    Parameters
    ----------
    centre
        (3,) centre in m.
    radius
        Radius in m, > 0.
    subdivisions
        Number of subdivisions n, 0 <= n <= 9.

    Returns
    -------
    TriangleMesh

    Examples
    --------
    >>> m = icosphere(subdivisions=1)
    >>> len(m.vertices), len(m.faces)
    (42, 80)
    """
    name = "icosphere"
    c, r = _sphere_arguments(name, centre, radius)
    if int(subdivisions) != subdivisions or not 0 <= subdivisions <= 9:
        raise LightlabError(f"{name}: subdivisions must be an integer in 0..9, got {subdivisions}")
    p = (1.0 + np.sqrt(5.0)) / 2.0
    verts = np.array(
        [[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
         [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=np.float64
    )  # fmt: skip
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64
    )  # fmt: skip
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    for _ in range(int(subdivisions)):
        # Midpoint of every edge, one new vertex per undirected edge.
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
        mids = verts[unique[:, 0]] + verts[unique[:, 1]]
        mids /= np.linalg.norm(mids, axis=1, keepdims=True)
        m = len(verts) + inverse.reshape(3, -1)  # m[0]: edge 01, m[1]: edge 12, m[2]: edge 20
        a, b, cc = faces.T
        faces = np.concatenate(
            [np.stack(t, axis=1) for t in ((a, m[0], m[2]), (b, m[1], m[0]), (cc, m[2], m[1]), (m[0], m[1], m[2]))]
        )
        verts = np.concatenate([verts, mids])
    return TriangleMesh(c + r * verts, faces, verts, source=name)


# --------------------------------------------------------------------------------------------
# Loaders


def _read_bytes(path: Path, kind: str) -> bytes:
    if not path.exists():
        raise LightlabError(f"{path}: {kind} file not found")
    if not path.is_file():
        raise LightlabError(f"{path}: is not a file")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise LightlabError(f"{path}: cannot read the {kind} file: {exc.strerror or exc}") from None


def _obj_index(token: str, count: int, path: Path, lineno: int, what: str) -> int:
    """A 1-based (or negative, relative) OBJ index as a 0-based index, checked against ``count``."""
    try:
        i = int(token)
    except ValueError:
        raise LightlabError(f"{path}: line {lineno}: {what} index {token!r} is not an integer") from None
    j = i - 1 if i > 0 else count + i
    if i == 0 or not 0 <= j < count:
        raise LightlabError(f"{path}: line {lineno}: {what} index {i} out of range (there are {count} so far)")
    return j


def load_obj(path: str | os.PathLike) -> TriangleMesh:
    """Load a Wavefront OBJ file as a triangle mesh.

    Reads ``v`` (x y z; an optional w or colour is ignored), ``vn``, ``vt`` (only counted, for
    index checks) and ``f`` in the forms ``v``, ``v/vt``, ``v//vn`` and ``v/vt/vn``, with 1-based or
    negative (relative) indices; polygons are fan-triangulated ``(p0, pi, pi+1)``. Other statements
    (``o``, ``g``, ``s``, ``usemtl``, ``mtllib``, ``l``, ``p``, ...) and comments are ignored.

    Normals: if every face corner references a ``vn``, the mesh gets those normals, with one mesh
    vertex per distinct (position, normal) pair (positions are duplicated where a vertex has
    several normals; vertices used by no face are dropped). If no corner references one, the mesh
    has no normals and all vertices are kept. Files mixing both are rejected.

    Parameters
    ----------
    path
        The ``.obj`` file (UTF-8 or ASCII text).

    Returns
    -------
    TriangleMesh
        With ``source`` set to ``path``.

    Raises
    ------
    LightlabError
        Missing or unreadable file, malformed line (with its number), index out of range,
        non-finite values, no faces, degenerate faces, more than :data:`MAX_FACES` triangles.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(tmp.name) / "quad.obj"
    >>> _ = p.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3 4\\n")
    >>> m = load_obj(p)
    >>> m.faces.tolist(), m.vertex_normals is None
    ([[0, 1, 2], [0, 2, 3]], True)
    >>> tmp.cleanup()
    """
    path = Path(path)
    data = _read_bytes(path, "OBJ")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LightlabError(f"{path}: not a text OBJ file (byte {exc.start} is not UTF-8)") from None
    positions: list[list[float]] = []
    normals: list[list[float]] = []
    n_texcoords = 0
    corners_v: list[int] = []
    corners_n: list[int] = []  # -1: this corner has no normal
    first_with = first_without = 0  # line numbers of the first face with / without normals

    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        keyword, *args = line.split()
        if keyword in ("v", "vn"):
            if len(args) < 3:
                raise LightlabError(f"{path}: line {lineno}: '{keyword}' needs 3 numbers, got {len(args)}")
            try:
                xyz = [float(a) for a in args[:3]]
            except ValueError:
                raise LightlabError(f"{path}: line {lineno}: '{keyword}' has a value that is not a number") from None
            if not all(np.isfinite(xyz)):
                raise LightlabError(f"{path}: line {lineno}: '{keyword}' value is not finite: {' '.join(args[:3])}")
            (positions if keyword == "v" else normals).append(xyz)
        elif keyword == "vt":
            n_texcoords += 1
        elif keyword == "f":
            if len(args) < 3:
                raise LightlabError(f"{path}: line {lineno}: face needs at least 3 vertices, got {len(args)}")
            fv, fn = [], []
            for token in args:
                parts = token.split("/")
                if len(parts) > 3 or parts[0] == "":
                    raise LightlabError(f"{path}: line {lineno}: malformed face vertex {token!r}")
                fv.append(_obj_index(parts[0], len(positions), path, lineno, "vertex"))
                if len(parts) >= 2 and parts[1] != "":
                    _obj_index(parts[1], n_texcoords, path, lineno, "texture coordinate")
                if len(parts) == 3 and parts[2] != "":
                    fn.append(_obj_index(parts[2], len(normals), path, lineno, "normal"))
            if fn and len(fn) != len(fv):
                raise LightlabError(f"{path}: line {lineno}: only some vertices of the face have normals")
            if fn:
                first_with = first_with or lineno
            else:
                first_without = first_without or lineno
            if first_with and first_without:
                raise LightlabError(
                    f"{path}: line {max(first_with, first_without)}: faces with normals (first on line "
                    f"{first_with}) and without (first on line {first_without}) are mixed"
                )
            for k in range(1, len(fv) - 1):  # fan triangulation
                corners_v += (fv[0], fv[k], fv[k + 1])
                if fn:
                    corners_n += (fn[0], fn[k], fn[k + 1])
            if len(corners_v) > 3 * MAX_FACES:
                raise LightlabError(f"{path}: line {lineno}: more than the limit of {MAX_FACES} triangles")

    if not corners_v:
        raise LightlabError(f"{path}: OBJ file has no faces")
    if not corners_n:
        v = np.array(positions, dtype=np.float64).reshape(-1, 3)
        return TriangleMesh(v, np.array(corners_v, dtype=np.int64).reshape(-1, 3), None, source=str(path))
    # One mesh vertex per distinct (position index, normal index) pair, in ascending order.
    cv, cn = np.array(corners_v, dtype=np.int64), np.array(corners_n, dtype=np.int64)
    pairs, inverse = np.unique(cv * len(normals) + cn, return_inverse=True)
    vertices = np.array(positions, dtype=np.float64)[pairs // len(normals)]
    vnormals = np.array(normals, dtype=np.float64)[pairs % len(normals)]
    used = np.unique(cn)
    zero = used[~(np.linalg.norm(np.array(normals, dtype=np.float64)[used], axis=1) > 0)]
    if len(zero):
        raise LightlabError(f"{path}: normal number {int(zero[0]) + 1} ('vn' statement) has zero length")
    return TriangleMesh(vertices, inverse.reshape(-1, 3), vnormals, source=str(path))


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


@dataclass(frozen=True)
class _PlyProperty:
    name: str
    dtype: str  # numpy type code without byte order, e.g. "f4"
    count_dtype: str | None = None  # for list properties: the type of the count


@dataclass(frozen=True)
class _PlyElement:
    name: str
    count: int
    properties: tuple[_PlyProperty, ...]
    header_line: int


def _parse_ply_header(data: bytes, path: Path) -> tuple[str, list[_PlyElement], int, int]:
    """(format, elements, byte offset of the body, number of header lines)."""
    if not data.startswith(b"ply"):
        raise LightlabError(f"{path}: not a PLY file (does not start with 'ply')")
    end = re.search(rb"end_header[ \t]*\r?\n", data)
    if end is None:
        raise LightlabError(f"{path}: PLY header has no 'end_header' line")
    try:
        header = data[: end.end()].decode("ascii")
    except UnicodeDecodeError:
        raise LightlabError(f"{path}: PLY header is not ASCII text") from None
    lines = header.splitlines()
    fmt = None
    elements: list[_PlyElement] = []
    current: tuple[str, int, list[_PlyProperty], int] | None = None

    def close() -> None:
        if current is not None:
            elements.append(_PlyElement(current[0], current[1], tuple(current[2]), current[3]))

    for lineno, line in enumerate(lines, start=1):
        words = line.split()
        if lineno == 1:
            if words != ["ply"]:
                raise LightlabError(f"{path}: line 1: not a PLY file (expected 'ply')")
            continue
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise LightlabError(f"{path}: line {lineno}: unsupported PLY format {' '.join(words[1:])!r}")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise LightlabError(f"{path}: line {lineno}: malformed element line {line.strip()!r}")
            close()
            current = (words[1], int(words[2]), [], lineno)
        elif words[0] == "property":
            if current is None:
                raise LightlabError(f"{path}: line {lineno}: property before any element")
            if len(words) == 3 and words[1] in _PLY_TYPES:
                current[2].append(_PlyProperty(words[2], _PLY_TYPES[words[1]]))
            elif (
                len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES
                and _PLY_TYPES[words[2]][0] in "iu" and _PLY_TYPES[words[3]][0] in "iuf"
            ):  # fmt: skip
                current[2].append(_PlyProperty(words[4], _PLY_TYPES[words[3]], _PLY_TYPES[words[2]]))
            else:
                raise LightlabError(f"{path}: line {lineno}: malformed property line {line.strip()!r}")
        elif words[0] == "end_header":
            close()
            break
        else:
            raise LightlabError(f"{path}: line {lineno}: unknown PLY header keyword {words[0]!r}")
    if fmt is None:
        raise LightlabError(f"{path}: PLY header has no 'format' line")
    return fmt, elements, end.end(), len(lines)


def _ply_ascii_fast(rows: list[str], el: _PlyElement) -> list | None:
    """Columns of an ASCII element whose rows all look alike, or None (then parse row by row).

    Vectorised: one flat token list for the whole element (no list per row, which would also
    wake the garbage collector a million times).
    """
    if not rows:
        return [np.zeros(0) for _ in el.properties]
    widths = set(map(len, map(str.split, rows)))
    if len(widths) != 1:
        return None
    (width,) = widths
    scalars = all(p.count_dtype is None for p in el.properties)
    if scalars and width != len(el.properties):
        return None
    if not scalars and (len(el.properties) != 1 or width < 1):
        return None
    try:
        table = np.array(" ".join(rows).split(), dtype=np.float64).reshape(len(rows), width)
    except ValueError:
        return None
    if scalars:
        return [table[:, k] for k in range(width)]
    if not np.all(table[:, 0] == width - 1):
        return None
    return [table[:, 1:]]


def _ply_ascii_body(body: bytes, elements: list[_PlyElement], first_line: int, path: Path) -> dict:
    """Each element's columns: 1-D arrays for scalars; a 2-D array or a list of rows for lists."""
    try:
        lines = body.decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise LightlabError(f"{path}: ASCII PLY body is not ASCII text") from None
    # One row per non-blank line (the format has no blank lines; some writers leave trailing ones).
    rows_at = [i for i, line in enumerate(lines) if line.strip()]
    out: dict = {}
    pos = 0
    for el in elements:
        at = rows_at[pos : pos + el.count]
        if len(at) < el.count:
            lineno = first_line + (rows_at[-1] + 2 if rows_at else 1)
            raise LightlabError(f"{path}: file ends at {el.name} {len(at)} of {el.count} (line {lineno})")
        pos += el.count
        fast = _ply_ascii_fast([lines[i] for i in at], el)
        if fast is not None:
            out[el.name] = fast
            continue
        columns: list[list] = [[] for _ in el.properties]
        for r, i in enumerate(at):
            row = lines[i].split()
            try:
                k = 0
                for c, prop in enumerate(el.properties):
                    if prop.count_dtype is None:
                        columns[c].append(float(row[k]))
                        k += 1
                    else:
                        n = int(row[k])
                        if n < 0 or k + 1 + n > len(row):
                            raise IndexError
                        columns[c].append([float(w) for w in row[k + 1 : k + 1 + n]])
                        k += 1 + n
                if k != len(row):
                    raise IndexError
            except (ValueError, IndexError):
                raise LightlabError(
                    f"{path}: line {first_line + i + 1}: malformed {el.name} row {r}: {lines[i].strip()[:60]!r}"
                ) from None
        out[el.name] = columns
    return out


def _ply_binary_body(body: bytes, elements: list[_PlyElement], order: str, path: Path) -> dict:
    """Each element's rows as a structured array (scalars) or a list of per-row value lists."""
    out: dict = {}
    offset = 0
    for el in elements:
        if all(p.count_dtype is None for p in el.properties):
            dtype = np.dtype([(f"p{k}", order + p.dtype) for k, p in enumerate(el.properties)])
            size = dtype.itemsize * el.count
            if offset + size > len(body):
                raise LightlabError(f"{path}: file ends inside the {el.count} {el.name} rows (truncated)")
            arr = np.frombuffer(body, dtype=dtype, count=el.count, offset=offset)
            out[el.name] = [arr[f"p{k}"] for k in range(len(el.properties))]
            offset += size
            continue
        # Fast path: one list property whose rows all have the same length (e.g. all triangles).
        if len(el.properties) == 1 and el.count > 0:
            prop = el.properties[0]
            cdt, idt = np.dtype(order + prop.count_dtype), np.dtype(order + prop.dtype)
            if offset + cdt.itemsize > len(body):
                raise LightlabError(f"{path}: file ends before the {el.name} rows (truncated)")
            n = int(np.frombuffer(body, dtype=cdt, count=1, offset=offset)[0])
            row = np.dtype([("n", cdt), ("v", idt, (max(n, 1),))]) if n > 0 else None
            if row is not None and offset + row.itemsize * el.count <= len(body):
                arr = np.frombuffer(body, dtype=row, count=el.count, offset=offset)
                if np.all(arr["n"] == n):
                    out[el.name] = [arr["v"]]
                    offset += row.itemsize * el.count
                    continue
        # General path: row by row.
        columns: list[list] = [[] for _ in el.properties]
        for r in range(el.count):
            for k, prop in enumerate(el.properties):
                try:
                    if prop.count_dtype is None:
                        dt = np.dtype(order + prop.dtype)
                        columns[k].append(np.frombuffer(body, dtype=dt, count=1, offset=offset)[0])
                        offset += dt.itemsize
                    else:
                        cdt, idt = np.dtype(order + prop.count_dtype), np.dtype(order + prop.dtype)
                        n = int(np.frombuffer(body, dtype=cdt, count=1, offset=offset)[0])
                        offset += cdt.itemsize
                        if n < 0:
                            raise LightlabError(f"{path}: {el.name} {r}: negative list length {n}")
                        columns[k].append(np.frombuffer(body, dtype=idt, count=n, offset=offset))
                        offset += idt.itemsize * n
                except ValueError:
                    raise LightlabError(f"{path}: file ends inside {el.name} {r} of {el.count} (truncated)") from None
        out[el.name] = columns
    return out


def load_ply(path: str | os.PathLike) -> TriangleMesh:
    """Load a PLY file (ASCII, binary little- or big-endian) as a triangle mesh.

    Uses the ``vertex`` element's ``x y z`` (and ``nx ny nz`` when all three are present, as
    vertex normals) and the ``face`` element's ``vertex_indices`` (or ``vertex_index``) list, with
    any integer count type (uchar, int, ...); polygons are fan-triangulated. Other properties and
    elements are read past and ignored.

    Parameters
    ----------
    path
        The ``.ply`` file.

    Returns
    -------
    TriangleMesh
        With ``source`` set to ``path``.

    Raises
    ------
    LightlabError
        Missing or unreadable file, malformed header or row (ASCII: with its line number),
        truncated binary data, missing x/y/z or face indices, index out of range, non-finite
        values, no faces, degenerate faces, more than :data:`MAX_FACES` faces.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(tmp.name) / "tri.ply"
    >>> _ = p.write_text("ply\\nformat ascii 1.0\\nelement vertex 3\\nproperty float x\\nproperty float y\\n"
    ...     "property float z\\nelement face 1\\nproperty list uchar int vertex_indices\\nend_header\\n"
    ...     "0 0 0\\n1 0 0\\n0 1 0\\n3 0 1 2\\n")
    >>> m = load_ply(p)
    >>> m.faces.tolist(), m.face_normals.tolist()
    ([[0, 1, 2]], [[0.0, 0.0, 1.0]])
    >>> tmp.cleanup()
    """
    path = Path(path)
    data = _read_bytes(path, "PLY")
    fmt, elements, body_start, header_lines = _parse_ply_header(data, path)
    by_name = {el.name: el for el in elements}
    vertex_el, face_el = by_name.get("vertex"), by_name.get("face")
    if vertex_el is None:
        raise LightlabError(f"{path}: PLY file has no 'vertex' element")
    if face_el is None or face_el.count == 0:
        raise LightlabError(f"{path}: PLY file has no faces")
    if face_el.count > MAX_FACES:
        raise LightlabError(f"{path}: {face_el.count} faces, more than the limit of {MAX_FACES}")
    vprops = [p.name for p in vertex_el.properties]
    for axis in ("x", "y", "z"):
        if axis not in vprops or vertex_el.properties[vprops.index(axis)].count_dtype is not None:
            raise LightlabError(f"{path}: PLY vertex element has no scalar '{axis}' property")
    fprops = [p.name for p in face_el.properties]
    index_name = next((n for n in ("vertex_indices", "vertex_index") if n in fprops), None)
    if index_name is None or face_el.properties[fprops.index(index_name)].count_dtype is None:
        raise LightlabError(f"{path}: PLY face element has no 'vertex_indices' list property")
    if face_el.properties[fprops.index(index_name)].dtype[0] == "f":
        raise LightlabError(f"{path}: PLY face vertex_indices must have an integer type")
    has_normals = all(n in vprops for n in ("nx", "ny", "nz"))
    # A binary file cannot hold more rows than bytes; check before allocating anything.
    if fmt != "ascii" and (vertex_el.count + face_el.count) > len(data):
        raise LightlabError(f"{path}: header promises more rows than the file has bytes (truncated)")

    # Elements after both 'vertex' and 'face' are not needed: stop reading there.
    needed = elements[: max(elements.index(vertex_el), elements.index(face_el)) + 1]
    if fmt == "ascii":
        cols = _ply_ascii_body(data[body_start:], needed, header_lines, path)
    else:
        cols = _ply_binary_body(data[body_start:], needed, "<" if fmt == "binary_little_endian" else ">", path)
    vcols = cols["vertex"]
    fcol = cols["face"][fprops.index(index_name)]

    def vcolumn(name: str) -> np.ndarray:
        return np.asarray(vcols[vprops.index(name)], dtype=np.float64).reshape(-1)

    vertices = np.stack([vcolumn(a) for a in ("x", "y", "z")], axis=1)
    normals = np.stack([vcolumn(a) for a in ("nx", "ny", "nz")], axis=1) if has_normals else None
    if isinstance(fcol, np.ndarray) and fcol.ndim == 2:  # every face has the same n vertices
        n = fcol.shape[1]
        if n < 3:
            raise LightlabError(f"{path}: face 0 has {n} vertices, needs at least 3")
        if not np.all(fcol == np.round(fcol)):
            i = int(np.argmax(np.any(fcol != np.round(fcol), axis=1)))
            raise LightlabError(f"{path}: face {i} has a non-integer vertex index")
        block = fcol.astype(np.int64)
        if len(block) * (n - 2) > MAX_FACES:
            raise LightlabError(f"{path}: {len(block) * (n - 2)} triangles, more than the limit of {MAX_FACES}")
        # Fan (p0, pk, pk+1), k = 1 .. n-2, keeping each polygon's triangles together.
        fans = [np.stack([block[:, 0], block[:, k], block[:, k + 1]], axis=1) for k in range(1, n - 1)]
        faces = np.stack(fans, axis=1).reshape(-1, 3)
    else:
        triangles: list[tuple[int, int, int]] = []
        for i, poly in enumerate(fcol):
            poly = np.asarray(poly, dtype=np.float64)
            if len(poly) < 3:
                raise LightlabError(f"{path}: face {i} has {len(poly)} vertices, needs at least 3")
            if not np.all(poly == np.round(poly)):
                raise LightlabError(f"{path}: face {i} has a non-integer vertex index")
            p = poly.astype(np.int64)
            triangles.extend((p[0], p[k], p[k + 1]) for k in range(1, len(p) - 1))
            if len(triangles) > MAX_FACES:
                raise LightlabError(f"{path}: more than the limit of {MAX_FACES} triangles")
        faces = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    return TriangleMesh(vertices, faces, normals, source=str(path))


def load_mesh(path: str | os.PathLike) -> TriangleMesh:
    """Load a ``.obj`` or ``.ply`` mesh, chosen by the file's suffix (case-insensitive).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> p = write_obj(uv_sphere(rings=3, segments=4), pathlib.Path(tmp.name) / "s.OBJ")
    >>> len(load_mesh(p).faces)
    16
    >>> tmp.cleanup()
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return load_obj(path)
    if suffix == ".ply":
        return load_ply(path)
    raise LightlabError(f"{path}: unsupported mesh format {path.suffix or '(no suffix)'!r}; expected .obj or .ply")


# --------------------------------------------------------------------------------------------
# Writers


def _write_text(path: Path, text: str, kind: str) -> Path:
    try:
        return write_text_atomically(path, text, encoding="ascii")
    except OSError as exc:
        raise LightlabError(f"{path}: cannot write the {kind} file: {exc.strerror or exc}") from None


def _rows(array: np.ndarray, fmt: str) -> str:
    return "".join(fmt % tuple(row) for row in array.tolist())


def write_obj(mesh: TriangleMesh, path: str | os.PathLike) -> Path:
    """Write a mesh as a Wavefront OBJ file (atomically), readable by :func:`load_obj` and Mitsuba.

    Coordinates are written with 17 significant digits, so they read back bit-exact. With vertex
    normals, faces are written ``f a//a b//b c//c``; without, ``f a b c`` (1-based).

    Parameters
    ----------
    mesh
        The mesh.
    path
        Destination file; its folder must exist.

    Returns
    -------
    Path
        The destination path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> tri = TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> p = write_obj(tri, pathlib.Path(tmp.name) / "tri.obj")
    >>> p.read_text().splitlines()[-1]
    'f 1 2 3'
    >>> tmp.cleanup()
    """
    path = Path(path)
    parts = [f"# lightlab TriangleMesh: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles\n"]
    parts.append(_rows(mesh.vertices, "v %.17g %.17g %.17g\n"))
    if mesh.vertex_normals is not None:
        parts.append(_rows(mesh.vertex_normals, "vn %.17g %.17g %.17g\n"))
        parts.append(_rows(np.repeat(mesh.faces + 1, 2, axis=1), "f %d//%d %d//%d %d//%d\n"))
    else:
        parts.append(_rows(mesh.faces + 1, "f %d %d %d\n"))
    return _write_text(path, "".join(parts), "OBJ")


def write_ply(mesh: TriangleMesh, path: str | os.PathLike) -> Path:
    """Write a mesh as an ASCII PLY file (atomically), readable by :func:`load_ply` and Mitsuba.

    Vertex properties are ``double x y z`` (plus ``double nx ny nz`` with vertex normals, which
    Mitsuba's ``ply`` plugin uses for shading) with 17 significant digits; faces are
    ``list uchar int vertex_indices``.

    Parameters
    ----------
    mesh
        The mesh.
    path
        Destination file; its folder must exist.

    Returns
    -------
    Path
        The destination path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> tri = TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> p = write_ply(tri, pathlib.Path(tmp.name) / "tri.ply")
    >>> p.read_text().splitlines()[-1], load_ply(p).vertices.tolist() == tri.vertices.tolist()
    ('3 0 1 2', True)
    >>> tmp.cleanup()
    """
    path = Path(path)
    has_n = mesh.vertex_normals is not None
    header = ["ply", "format ascii 1.0", "comment written by lightlab", f"element vertex {len(mesh.vertices)}"]
    header += [f"property double {a}" for a in ("x", "y", "z")]
    if has_n:
        header += [f"property double {a}" for a in ("nx", "ny", "nz")]
    header += [f"element face {len(mesh.faces)}", "property list uchar int vertex_indices", "end_header"]
    vdata = np.concatenate([mesh.vertices, mesh.vertex_normals], axis=1) if has_n else mesh.vertices
    body = _rows(vdata, " ".join(["%.17g"] * vdata.shape[1]) + "\n") + _rows(mesh.faces, "3 %d %d %d\n")
    return _write_text(path, "\n".join(header) + "\n" + body, "PLY")
