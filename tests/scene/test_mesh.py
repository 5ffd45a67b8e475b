"""``lightlab.scene.mesh``: the triangle-mesh value type, sphere generators, OBJ/PLY loaders and writers.

Expected values are derived independently of the code under test: sphere area and volume from the
closed forms 4 pi r^2 and 4/3 pi r^3 (the volume through the divergence theorem,
V = 1/6 sum v0 . (v1 x v2)), normals from hand-worked cross products, binary PLY files packed by
hand with ``struct``.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

import lightlab.scene.mesh as mesh_module
from lightlab.errors import LightlabError
from lightlab.scene.mesh import (
    MAX_FACES,
    TriangleMesh,
    icosphere,
    load_mesh,
    load_obj,
    load_ply,
    uv_sphere,
    write_obj,
    write_ply,
)

EXACT = 0.0
ROUND_OFF = 1e-12

TRI_V = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]


def enclosed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Divergence theorem: V = 1/3 closed-surface integral of x . n dA = 1/6 sum v0 . (v1 x v2)."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    return float(np.sum(np.einsum("ij,ij->i", v0, np.cross(v1, v2))) / 6.0)


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Heron's formula, independent of the cross product used by the code."""
    a = np.linalg.norm(vertices[faces[:, 1]] - vertices[faces[:, 0]], axis=1)
    b = np.linalg.norm(vertices[faces[:, 2]] - vertices[faces[:, 1]], axis=1)
    c = np.linalg.norm(vertices[faces[:, 0]] - vertices[faces[:, 2]], axis=1)
    s = (a + b + c) / 2
    return np.sqrt(np.maximum(s * (s - a) * (s - b) * (s - c), 0.0))


def assert_names(exc: pytest.ExceptionInfo, path, *fragments: str) -> None:
    message = str(exc.value)
    assert str(path) in message, message
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message


class TestTriangleMesh:
    def test_face_normal_follows_the_right_hand_rule(self):
        ccw = TriangleMesh(TRI_V, [[0, 1, 2]])
        cw = TriangleMesh(TRI_V, [[0, 2, 1]])
        assert ccw.face_normals.tolist() == [[0.0, 0.0, 1.0]]
        assert cw.face_normals.tolist() == [[0.0, 0.0, -1.0]]

    def test_tilted_face_normal_and_area(self):
        # Triangle in the plane x + y + z = 1 through the three unit points: normal (1,1,1)/sqrt 3,
        # area sqrt(3)/2 (an equilateral triangle of side sqrt 2).
        m = TriangleMesh([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2]])
        np.testing.assert_allclose(m.face_normals, [[3**-0.5] * 3], rtol=ROUND_OFF)
        np.testing.assert_allclose(m.face_areas, [3**0.5 / 2], rtol=ROUND_OFF)

    def test_arrays_are_converted_and_read_only(self):
        m = TriangleMesh(np.array(TRI_V, dtype=np.float32), np.array([[0, 1, 2]], dtype=np.int32))
        assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
        with pytest.raises(ValueError):
            m.vertices[0, 0] = 5.0
        with pytest.raises(ValueError):
            m.faces[0, 0] = 1

    def test_given_normals_are_normalised(self):
        m = TriangleMesh(TRI_V, [[0, 1, 2]], [[0, 0, 2.0], [0, 3.0, 4.0], [1e-3, 0, 0]])
        assert m.vertex_normals.tolist() == [[0, 0, 1.0], [0, 0.6, 0.8], [1.0, 0, 0]]

    def test_area_weighted_vertex_normals(self):
        # Vertex 0 is shared by a face in z = 0 of area 2 (normal +z) and a face in x = 0 of
        # area 0.5 (normal +x): area weighting gives normalize(2 z + 0.5 x).
        v = [[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 1], [0, 1, 0]]
        m = TriangleMesh(v, [[0, 1, 2], [0, 4, 3]])
        n = m.with_vertex_normals().vertex_normals
        np.testing.assert_allclose(n[0], np.array([0.5, 0, 2]) / np.hypot(0.5, 2), rtol=ROUND_OFF)
        assert n[1].tolist() == [0, 0, 1] and n[3].tolist() == [1, 0, 0]
        assert m.with_vertex_normals().faces is m.faces or np.array_equal(m.with_vertex_normals().faces, m.faces)

    def test_existing_vertex_normals_are_kept(self):
        s = uv_sphere(rings=3, segments=4)
        assert s.with_vertex_normals() is s

    def test_smooth_normals_of_a_sphere_converge_to_the_radial_direction(self):
        # The UV sphere's diagonals all lean one way, so area-weighted normals are off by O(h):
        # the worst error halves when the tessellation is refined twice over. At the poles the
        # triangle fan is symmetric and the normal is exactly radial.
        worst = []
        for n in (8, 16, 32):
            s = uv_sphere(rings=n, segments=2 * n)
            smooth = TriangleMesh(s.vertices, s.faces).with_vertex_normals().vertex_normals
            err = np.linalg.norm(smooth - s.vertex_normals, axis=1)
            assert err[0] < ROUND_OFF and err[-1] < ROUND_OFF
            worst.append(err.max())
        assert worst[-1] < 0.02
        assert worst[0] / worst[1] > 1.8 and worst[1] / worst[2] > 1.8

    def test_bounding_sphere_contains_every_vertex(self):
        rng = np.random.default_rng(1)
        v = rng.normal(size=(50, 3)) * [1, 5, 0.2] + [3, -2, 7]
        m = TriangleMesh(v, [[i, i + 1, i + 2] for i in range(48)])
        centre, radius = m.bounding_sphere
        assert np.all(np.linalg.norm(v - centre, axis=1) <= radius)
        assert radius == pytest.approx(np.max(np.linalg.norm(v - centre, axis=1)), rel=ROUND_OFF)

    def test_transformed_scales_areas_and_keeps_unit_normals(self):
        s = uv_sphere(rings=6, segments=8)
        t = s.transformed(3.0, (1, 2, 3))
        np.testing.assert_allclose(t.face_areas, 9 * s.face_areas, rtol=ROUND_OFF)
        np.testing.assert_allclose(t.vertex_normals, s.vertex_normals, atol=ROUND_OFF)
        ellipsoid = s.transformed((1.0, 2.0, 4.0))
        np.testing.assert_allclose(np.linalg.norm(ellipsoid.vertex_normals, axis=1), 1.0, rtol=ROUND_OFF)
        with pytest.raises(LightlabError, match="scale"):
            s.transformed(-1.0)

    @pytest.mark.parametrize(
        "vertices, faces, normals, fragment",
        [
            (TRI_V, np.zeros((0, 3), int), None, "no faces"),
            ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], None, "vertex 0 is not finite"),
            ([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], None, "not finite"),
            (TRI_V, [[0, 1, 3]], None, "out of range"),
            (TRI_V, [[0, 1, -1]], None, "out of range"),
            (TRI_V, [[0, 1, 2], [0, 1, 1]], None, "face 1"),
            ([[0, 0, 0], [1, 1, 1], [2, 2, 2]], [[0, 1, 2]], None, "degenerate"),
            (TRI_V, [[0, 1]], None, "shape"),
            (TRI_V, [[0, 1, 2]], [[0, 0, 1], [0, 0, 1], [0, 0, 0]], "vertex normal 2"),
            (TRI_V, [[0, 1, 2]], [[0, 0, 1], [0, np.nan, 1], [0, 0, 1]], "vertex normal 1"),
            (TRI_V, [[0, 1, 2]], [[0, 0, 1]], "vertex normals must have shape"),
        ],
    )
    def test_invalid_meshes_are_rejected_in_one_line(self, vertices, faces, normals, fragment):
        with pytest.raises(LightlabError) as exc:
            TriangleMesh(vertices, faces, normals, source="thing.obj")
        assert_names(exc, "thing.obj", fragment)

    def test_degenerate_count_and_first_face_are_named(self):
        v = TRI_V + [[2.0, 0.0, 0.0]]
        with pytest.raises(LightlabError) as exc:
            TriangleMesh(v, [[0, 1, 2], [0, 1, 3], [1, 3, 0]], source="m")
        assert_names(exc, "m", "2 degenerate", "face 1")

    def test_face_cap(self, monkeypatch):
        assert MAX_FACES == 10**7
        monkeypatch.setattr(mesh_module, "MAX_FACES", 1)
        with pytest.raises(LightlabError, match="limit"):
            TriangleMesh(TRI_V + [[1, 1, 0]], [[0, 1, 2], [1, 3, 2]])


class TestUvSphere:
    @pytest.mark.parametrize("rings, segments", [(2, 3), (3, 4), (7, 5), (16, 32)])
    def test_vertex_and_face_counts(self, rings, segments):
        m = uv_sphere(rings=rings, segments=segments)
        assert len(m.vertices) == (rings - 1) * segments + 2
        assert len(m.faces) == 2 * segments * (rings - 1)
        # Closed surface: Euler characteristic V - E + F = 2, and each edge is in exactly two faces.
        edges = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), axis=1)
        unique, counts = np.unique(edges, axis=0, return_counts=True)
        assert np.all(counts == 2)
        assert len(m.vertices) - len(unique) + len(m.faces) == 2

    def test_vertices_lie_on_the_sphere_with_radial_normals(self):
        c, r = np.array([0.5, -1.0, 2.0]), 0.75
        m = uv_sphere(c, r, rings=9, segments=13)
        np.testing.assert_allclose(np.linalg.norm(m.vertices - c, axis=1), r, rtol=ROUND_OFF)
        np.testing.assert_allclose(m.vertex_normals, (m.vertices - c) / r, atol=ROUND_OFF)
        assert m.vertices[0].tolist() == pytest.approx([0.5, -1.0, 2.75])  # north pole at +z

    @pytest.mark.parametrize("rings, segments", [(2, 3), (5, 7), (12, 24)])
    def test_every_face_faces_outward(self, rings, segments):
        c = np.array([1.0, 2.0, -3.0])
        m = uv_sphere(c, 2.0, rings, segments)
        centroids = m.vertices[m.faces].mean(axis=1)
        assert np.all(np.einsum("ij,ij->i", m.face_normals, centroids - c) > 0)

    def test_area_and_volume_converge_from_below(self):
        r = 1.3
        area, volume = 4 * np.pi * r**2, 4 / 3 * np.pi * r**3
        errors = []
        for n in (4, 8, 16, 32, 64):
            m = uv_sphere((0.2, -0.1, 0.4), r, rings=n, segments=2 * n)
            np.testing.assert_allclose(m.face_areas, triangle_areas(m.vertices, m.faces), rtol=1e-9)
            a, v = m.surface_area, enclosed_volume(m.vertices, m.faces)
            assert a < area and v < volume
            errors.append((area - a, volume - v))
        errors = np.array(errors)
        assert np.all(np.diff(errors, axis=0) < 0)
        # Second-order convergence: halving the edge length divides the error by about 4.
        assert np.all(errors[-2] / errors[-1] > 3.5)
        assert errors[-1, 0] / area < 1e-3 and errors[-1, 1] / volume < 2e-3

    @pytest.mark.parametrize(
        "kwargs, fragment",
        [
            ({"radius": 0.0}, "radius"),
            ({"radius": np.nan}, "radius"),
            ({"rings": 1}, "rings"),
            ({"segments": 2}, "segments"),
            ({"rings": 2.5}, "rings"),
            ({"centre": (0, 0)}, "centre"),
        ],
    )
    def test_invalid_arguments(self, kwargs, fragment):
        with pytest.raises(LightlabError) as exc:
            uv_sphere(**kwargs)
        assert_names(exc, "uv_sphere", fragment)


class TestIcosphere:
    @pytest.mark.parametrize("n", [0, 1, 2, 3])
    def test_counts_closed_and_outward(self, n):
        c = np.array([0.0, 1.0, 0.0])
        m = icosphere(c, 2.0, n)
        assert len(m.vertices) == 10 * 4**n + 2 and len(m.faces) == 20 * 4**n
        np.testing.assert_allclose(np.linalg.norm(m.vertices - c, axis=1), 2.0, rtol=ROUND_OFF)
        centroids = m.vertices[m.faces].mean(axis=1)
        assert np.all(np.einsum("ij,ij->i", m.face_normals, centroids - c) > 0)
        edges = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), axis=1)
        assert np.all(np.unique(edges, axis=0, return_counts=True)[1] == 2)

    def test_area_and_volume_converge_from_below(self):
        area, volume = 4 * np.pi, 4 / 3 * np.pi
        prev = (np.inf, np.inf)
        for n in range(5):
            m = icosphere(subdivisions=n)
            err = (area - m.surface_area, volume - enclosed_volume(m.vertices, m.faces))
            assert 0 < err[0] < prev[0] and 0 < err[1] < prev[1]
            prev = err
        assert prev[0] / area < 2e-3

    def test_icosahedron_area(self):
        # Regular icosahedron inscribed in the unit sphere: edge a = 4 / sqrt(10 + 2 sqrt 5),
        # area 5 sqrt(3) a^2.
        a = 4 / np.sqrt(10 + 2 * np.sqrt(5))
        assert icosphere(subdivisions=0).surface_area == pytest.approx(5 * np.sqrt(3) * a**2, rel=ROUND_OFF)

    def test_invalid_subdivisions(self):
        with pytest.raises(LightlabError, match="icosphere: subdivisions"):
            icosphere(subdivisions=-1)


class TestObj:
    def test_round_trip_without_normals(self, tmp_path):
        rng = np.random.default_rng(2)
        m = TriangleMesh(rng.normal(size=(30, 3)), [[i, i + 1, i + 2] for i in range(28)])
        back = load_obj(write_obj(m, tmp_path / "m.obj"))
        assert np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, m.faces)
        assert back.vertex_normals is None
        assert back.source == str(tmp_path / "m.obj")

    def test_round_trip_with_normals_is_bit_exact(self, tmp_path):
        m = uv_sphere((0.1, 0.2, 0.3), 0.7, rings=5, segments=6)
        back = load_obj(write_obj(m, tmp_path / "s.obj"))
        assert np.array_equal(back.vertices, m.vertices)
        assert np.array_equal(back.faces, m.faces)
        assert np.array_equal(back.vertex_normals, m.vertex_normals)

    def test_face_forms_negative_indices_and_fans(self, tmp_path):
        text = """# a unit square and a triangle, in every face form
            o thing
            v 0 0 0
            v 1 0 0
            v 1 1 0
            v 0 1 0 1.0
            vt 0 0
            vt 1 0
            vt 1 1
            s off
            usemtl white
            f 1/1 2/2 3/3 4/3
            f -4 -3 -1
            l 1 2
        """
        p = tmp_path / "forms.obj"
        p.write_text(text)
        m = load_obj(p)
        assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 3]]
        assert m.vertex_normals is None and len(m.vertices) == 4

    def test_per_corner_normals_duplicate_vertices(self, tmp_path):
        # Two faces of a cube meeting at the edge (v2, v3): each corner carries its face's normal,
        # so the shared positions appear once per normal.
        p = tmp_path / "corner.obj"
        p.write_text(
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 1 1\nv 0 1 1\n"
            "vn 0 0 -2\nvn 0 1 0\n"
            "f 1//1 4//1 3//1 2//1\n"  # bottom, z = 0, outward -z
            "f 4//2 6//2 5//2 3//2\n"  # side, y = 1, outward +y
        )
        m = load_obj(p)
        assert len(m.vertices) == 8 and len(m.faces) == 4
        np.testing.assert_array_equal(m.vertex_normals[m.faces[:2]].reshape(-1, 3), [[0, 0, -1]] * 6)
        np.testing.assert_array_equal(m.vertex_normals[m.faces[2:]].reshape(-1, 3), [[0, 1, 0]] * 6)
        np.testing.assert_array_equal(m.face_normals, [[0, 0, -1], [0, 0, -1], [0, 1, 0], [0, 1, 0]])
        assert sorted(map(tuple, m.vertices.tolist())).count((1.0, 1.0, 0.0)) == 2

    def test_v_vt_vn_form(self, tmp_path):
        p = tmp_path / "full.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/-1\n")
        m = load_obj(p)
        assert m.vertex_normals.tolist() == [[0, 0, 1.0]] * 3

    @pytest.mark.parametrize(
        "text, fragments",
        [
            ("v 0 0 0\nv 1 0 x\nv 0 1 0\nf 1 2 3\n", ("line 2", "not a number")),
            ("v 0 0 0\nv 1 0\nf 1 2 3\n", ("line 2", "needs 3")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", ("line 4", "out of range")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", ("line 4", "out of range")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", ("line 4", "out of range")),
            ("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", ("line 1", "out of range")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", ("line 4", "at least 3")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 a\n", ("line 4", "not an integer")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n", ("line 4", "normal index")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2 2 3\n", ("line 4", "texture coordinate")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n", ("line 4", "malformed")),
            ("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", ("line 1", "not finite")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn inf 0 1\nf 1 2 3\n", ("line 4", "not finite")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", ("no faces",)),
            ("", ("no faces",)),
            ("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 4\nf 1 2 3\n", ("degenerate", "face 1")),
            (
                "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 2 4 3\n",
                ("line 7", "mixed"),
            ),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2 3//1\n", ("line 5", "some vertices")),
            ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nf 1//1 2//1 3//1\n", ("normal number 1", "zero length")),
        ],
    )
    def test_malformed_files_name_the_file(self, tmp_path, text, fragments):
        p = tmp_path / "bad.obj"
        p.write_text(text)
        with pytest.raises(LightlabError) as exc:
            load_obj(p)
        assert_names(exc, p, *fragments)

    def test_binary_garbage(self, tmp_path):
        p = tmp_path / "garbage.obj"
        p.write_bytes(bytes(range(256)) * 4)
        with pytest.raises(LightlabError) as exc:
            load_obj(p)
        assert_names(exc, p)

    def test_missing_file_and_folder(self, tmp_path):
        with pytest.raises(LightlabError) as exc:
            load_obj(tmp_path / "nope.obj")
        assert_names(exc, tmp_path / "nope.obj", "not found")
        with pytest.raises(LightlabError) as exc:
            load_obj(tmp_path)
        assert_names(exc, tmp_path, "not a file")

    def test_triangle_cap(self, tmp_path, monkeypatch):
        monkeypatch.setattr(mesh_module, "MAX_FACES", 3)
        p = tmp_path / "big.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0 0\nv -1 -1 0\nf 1 2 3 4 5 6\n")
        with pytest.raises(LightlabError) as exc:
            load_obj(p)
        assert_names(exc, p, "limit")


def ply_header(fmt: str, n_vertices: int, n_faces: int, vertex_props: str, face_prop: str) -> bytes:
    lines = ["ply", f"format {fmt} 1.0", "comment hand-written for lightlab's tests", f"element vertex {n_vertices}"]
    lines += [f"property {p}" for p in vertex_props.split(",")]
    lines += [f"element face {n_faces}", f"property {face_prop}", "end_header"]
    return ("\n".join(lines) + "\n").encode("ascii")


XYZ = "float x,float y,float z"
INDICES = "list uchar int vertex_indices"

# A unit square as one quad and one extra triangle above it: 5 vertices, 3 triangles after fanning.
SQUARE_V = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]]
SQUARE_TRIANGLES = [[0, 1, 2], [0, 2, 3], [0, 1, 4]]


class TestPly:
    def test_ascii_round_trip_with_and_without_normals(self, tmp_path):
        s = uv_sphere((0.3, 0.2, 0.1), 0.9, rings=5, segments=7)
        for m in (s, TriangleMesh(s.vertices, s.faces)):
            back = load_ply(write_ply(m, tmp_path / "s.ply"))
            assert np.array_equal(back.vertices, m.vertices) and np.array_equal(back.faces, m.faces)
            if m.vertex_normals is None:
                assert back.vertex_normals is None
            else:
                assert np.array_equal(back.vertex_normals, m.vertex_normals)

    def test_binary_little_endian_triangles_uchar_counts(self, tmp_path):
        m = uv_sphere(rings=4, segments=5)
        props = XYZ + ",float nx,float ny,float nz"
        head = ply_header("binary_little_endian", len(m.vertices), len(m.faces), props, INDICES)
        body = b"".join(struct.pack("<6f", *p, *n) for p, n in zip(m.vertices, m.vertex_normals))
        body += b"".join(struct.pack("<B3i", 3, *f) for f in m.faces)
        p = tmp_path / "bin.ply"
        p.write_bytes(head + body)
        back = load_ply(p)
        np.testing.assert_array_equal(back.vertices, m.vertices.astype(np.float32))
        np.testing.assert_array_equal(back.faces, m.faces)
        np.testing.assert_allclose(back.vertex_normals, m.vertex_normals, atol=1e-7)

    def test_binary_little_endian_mixed_polygons_int_counts_and_extra_data(self, tmp_path):
        extra = b"property uchar flags\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header"
        head = ply_header(
            "binary_little_endian", 5, 2, "double x,double y,double z,uchar red", "list int uint vertex_indices"
        ).replace(b"end_header", extra)
        body = b"".join(struct.pack("<3dB", *v, 200) for v in SQUARE_V)
        body += struct.pack("<i4IB", 4, 0, 1, 2, 3, 7) + struct.pack("<i3IB", 3, 0, 1, 4, 7)
        body += struct.pack("<2i", 0, 1)
        p = tmp_path / "mixed.ply"
        p.write_bytes(head + body)
        back = load_ply(p)
        assert back.vertices.tolist() == SQUARE_V and back.faces.tolist() == SQUARE_TRIANGLES
        assert back.vertex_normals is None

    def test_binary_quads_fast_path_keeps_polygon_order(self, tmp_path):
        v = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]]
        head = ply_header("binary_little_endian", 6, 2, XYZ, INDICES)
        body = b"".join(struct.pack("<3f", *p) for p in v) + struct.pack("<B4iB4i", 4, 0, 1, 2, 3, 4, 1, 4, 5, 2)
        p = tmp_path / "quads.ply"
        p.write_bytes(head + body)
        assert load_ply(p).faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]

    def test_binary_big_endian(self, tmp_path):
        head = ply_header("binary_big_endian", 3, 1, XYZ, INDICES)
        body = b"".join(struct.pack(">3f", *v) for v in TRI_V) + struct.pack(">B3i", 3, 0, 1, 2)
        p = tmp_path / "be.ply"
        p.write_bytes(head + body)
        m = load_ply(p)
        assert m.vertices.tolist() == TRI_V and m.faces.tolist() == [[0, 1, 2]]

    def test_ascii_polygons_and_crlf_header(self, tmp_path):
        text = ply_header("ascii", 5, 2, XYZ, "list uchar int vertex_index").decode()
        text = text.replace("\n", "\r\n") + "".join(" ".join(map(str, v)) + "\n" for v in SQUARE_V)
        text += "4 0 1 2 3\n3 0 1 4\n\n"
        p = tmp_path / "poly.ply"
        p.write_bytes(text.encode())
        assert load_ply(p).faces.tolist() == SQUARE_TRIANGLES

    @pytest.mark.parametrize(
        "body, fragments",
        [
            ("0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", ("out of range",)),
            ("0 0 0\n1 0 x\n0 1 0\n3 0 1 2\n", ("line 12", "vertex row 1")),
            ("0 0 0\n1 0 0 7\n0 1 0\n3 0 1 2\n", ("line 12", "vertex row 1")),
            ("0 0 0\n1 0 0\n0 1 0\n3 0 1\n", ("line 14", "face row 0")),
            ("0 0 0\n1 0 0\n0 1 0\n2 0 1\n", ("face 0", "at least 3")),
            ("0 0 0\n1 0 0\n", ("file ends", "line 13")),
            ("0 0 nan\n1 0 0\n0 1 0\n3 0 1 2\n", ("not finite",)),
            ("0 0 0\n1 1 1\n2 2 2\n3 0 1 2\n", ("degenerate", "face 0")),
        ],
    )
    def test_malformed_ascii_bodies(self, tmp_path, body, fragments):
        p = tmp_path / "bad.ply"
        p.write_bytes(ply_header("ascii", 3, 1, XYZ, INDICES) + body.encode())
        with pytest.raises(LightlabError) as exc:
            load_ply(p)
        assert_names(exc, p, *fragments)

    @pytest.mark.parametrize(
        "header, fragments",
        [
            (b"plx\n", ("not a PLY file",)),
            (b"ply\nformat ascii 1.0\nelement vertex 3\n", ("end_header",)),
            (b"ply\nformat binary_middle_endian 1.0\nend_header\n", ("line 2", "unsupported PLY format")),
            (b"ply\nelement vertex 3\nend_header\n", ("no 'format'",)),
            (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", ("line 3", "before any element")),
            (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty quad x\nend_header\n", ("line 4", "property")),
            (b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n", ("line 3", "element")),
            (b"ply\nformat ascii 1.0\nbanana\nend_header\n", ("line 3", "unknown")),
            (b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nend_header\n", ("no faces",)),
            (b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n",
             ("no 'vertex' element",)),
            (ply_header("ascii", 3, 1, "float x,float y", INDICES), ("'z'",)),
            (ply_header("ascii", 3, 1, XYZ, "int vertex_indices"), ("vertex_indices",)),
            (ply_header("ascii", 3, 1, XYZ, "list uchar float vertex_indices"),
             ("integer type",)),
        ],
    )  # fmt: skip
    def test_malformed_headers(self, tmp_path, header, fragments):
        p = tmp_path / "head.ply"
        p.write_bytes(header)
        with pytest.raises(LightlabError) as exc:
            load_ply(p)
        assert_names(exc, p, *fragments)

    @pytest.mark.parametrize("cut", [1, 13, 40])
    def test_truncated_binary(self, tmp_path, cut):
        head = ply_header("binary_little_endian", 3, 1, XYZ, INDICES)
        body = b"".join(struct.pack("<3f", *v) for v in TRI_V) + struct.pack("<B3i", 3, 0, 1, 2)
        p = tmp_path / "cut.ply"
        p.write_bytes(head + body[: len(body) - cut])
        with pytest.raises(LightlabError) as exc:
            load_ply(p)
        assert_names(exc, p, "truncated")

    def test_huge_counts_in_a_small_binary_file(self, tmp_path):
        p = tmp_path / "liar.ply"
        p.write_bytes(ply_header("binary_little_endian", 10**9, 1000, XYZ, INDICES) + b"\0" * 64)
        with pytest.raises(LightlabError) as exc:
            load_ply(p)
        assert_names(exc, p, "truncated")

    def test_face_cap_from_the_header(self, tmp_path):
        p = tmp_path / "huge.ply"
        p.write_bytes(ply_header("ascii", 3, MAX_FACES + 1, XYZ, INDICES))
        with pytest.raises(LightlabError) as exc:
            load_ply(p)
        assert_names(exc, p, "limit")

    def test_missing_file(self, tmp_path):
        with pytest.raises(LightlabError) as exc:
            load_ply(tmp_path / "nope.ply")
        assert_names(exc, tmp_path / "nope.ply", "not found")


class TestLoadMesh:
    def test_dispatch_by_suffix(self, tmp_path):
        m = uv_sphere(rings=3, segments=5)
        assert len(load_mesh(write_ply(m, tmp_path / "a.PLY")).faces) == len(m.faces)
        assert len(load_mesh(write_obj(m, tmp_path / "a.obj")).faces) == len(m.faces)

    def test_unknown_suffix(self, tmp_path):
        p = tmp_path / "a.stl"
        p.write_text("solid")
        with pytest.raises(LightlabError) as exc:
            load_mesh(p)
        assert_names(exc, p, ".stl")


class TestWriters:
    def test_failed_write_leaves_the_old_file(self, tmp_path, monkeypatch):
        p = write_obj(uv_sphere(rings=3, segments=3), tmp_path / "m.obj")
        before = p.read_bytes()

        def fail(src, dst):
            raise OSError(28, "No space left on device")

        monkeypatch.setattr("lightlab.io.os.replace", fail)
        with pytest.raises(LightlabError) as exc:
            write_ply(uv_sphere(rings=4, segments=4), tmp_path / "m.obj")
        assert_names(exc, p, "No space left")
        assert p.read_bytes() == before
        assert [q.name for q in tmp_path.iterdir()] == ["m.obj"]

    def test_missing_folder(self, tmp_path):
        with pytest.raises(LightlabError) as exc:
            write_obj(uv_sphere(rings=3, segments=3), tmp_path / "no" / "m.obj")
        assert_names(exc, tmp_path / "no" / "m.obj", "cannot write")


@pytest.mark.mitsuba
class TestMitsubaReadsTheWrittenFiles:
    @pytest.mark.parametrize("kind, writer", [("ply", write_ply), ("obj", write_obj)])
    def test_positions_normals_and_area(self, tmp_path, kind, writer):
        mi = pytest.importorskip("mitsuba")
        mi.set_variant("scalar_rgb")
        m = uv_sphere((0.1, -0.2, 0.3), 0.8, rings=5, segments=6)
        shape = mi.load_dict({"type": kind, "filename": str(writer(m, tmp_path / f"s.{kind}"))})
        params = mi.traverse(shape)
        positions = np.array(params["vertex_positions"]).reshape(-1, 3)
        normals = np.array(params["vertex_normals"]).reshape(-1, 3)
        faces = np.array(params["faces"]).reshape(-1, 3)
        # Mitsuba stores float32; compare triangle by triangle, whatever its vertex order.
        np.testing.assert_allclose(positions[faces], m.vertices[m.faces], atol=1e-6)
        np.testing.assert_allclose(normals[faces], m.vertex_normals[m.faces], atol=1e-6)
        assert shape.surface_area() == pytest.approx(m.surface_area, rel=1e-6)
