"""Fuzzing the scene loader: generated TOML scene files, valid and invalid.

Every generated file must either load -- and then lightlab's probes and a tiny render of it are
finite -- or be refused with one :class:`~lightlab.errors.LightlabError` line that starts with the
file's path. Any other exception, a multi-line message or a NaN leaving lightlab is a bug.

The documents are built from a grammar of pieces of the real schema (reference_scenes/README.md):
right keys and typos, right and wrong types, NaN / Inf / negative / huge / tiny numbers, empty,
short and 10^4-element arrays, zero vectors, missing required keys, unknown check names, probes on
and off surfaces, and now and then a broken line of TOML. Hypothesis runs derandomised, so CI sees
the same cases every time; the count of files tried is reported as a warning in pytest's summary.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lightlab.errors import LightlabError
from lightlab.render.renderer import Renderer
from lightlab.scene import load_scene
from lightlab.scene.checks import CHECKS
from lightlab.scene.schema import Camera

MAX_EXAMPLES = 300
HUGE = 10_000  # elements of the "huge array" piece (the loader must refuse it cheaply)

COUNTS = {"tried": 0, "loaded": 0, "refused": 0, "rendered": 0, "probes": 0}


class FuzzCount(UserWarning):
    """Carries the number of fuzz cases into pytest's warnings summary."""


# -- TOML writer (inline tables only: enough for every shape of document) ---------------------

class Raw(str):
    """Text written into the document verbatim (a deliberately broken piece)."""


def toml_value(v) -> str:
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def toml_key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else toml_value(k)


def toml_document(doc: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in doc.items())


# -- pieces -----------------------------------------------------------------------------------

nasty_numbers = st.sampled_from([0.0, -0.0, -1.0, -1e-12, 1e-300, 5e-324, 1e300, 1.7e308, math.nan, math.inf,
                                 -math.inf, 90.0, 179.0, 180.0, 1e-9, 4096, 4097, 0, -1, 65537, 1 << 40])
ordinary_numbers = st.one_of(st.integers(-3, 8), st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False))
numbers = st.one_of(ordinary_numbers, ordinary_numbers, nasty_numbers,
                    st.floats(allow_nan=True, allow_infinity=True))
wrong_types = st.one_of(st.text(max_size=5), st.booleans(), st.just([]), st.just({}), st.just({"x": 1}),
                        st.just([[1.0, 2.0, 3.0]]), st.just(["a", "b", "c"]))
huge_array = st.just(Raw("[" + ", ".join(["1.0"] * HUGE) + "]"))


def vectors(good=st.lists(ordinary_numbers, min_size=3, max_size=3)):
    return st.one_of(good, good, good, st.lists(numbers, min_size=3, max_size=3),
                     st.just([0.0, 0.0, 0.0]), st.lists(ordinary_numbers, min_size=0, max_size=5),
                     huge_array, wrong_types)


def colours():
    good = st.one_of(st.floats(0.0, 5.0), st.lists(st.floats(0.0, 5.0), min_size=3, max_size=3))
    return st.one_of(good, good, good, numbers, st.lists(numbers, min_size=3, max_size=3),
                     st.lists(numbers, min_size=0, max_size=4), huge_array, wrong_types)


def value_of(kind: str):
    """A value for a key of this kind: mostly plausible, sometimes wild."""
    wild = st.one_of(numbers, wrong_types, vectors(), huge_array)
    good = {
        "point": vectors(),
        "dir": vectors(st.sampled_from([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.3, -0.2, 1.0],
                                        [0.0, 1.0, 0.0], [1e-300, 0.0, 1e-300]])),
        "colour": colours(),
        "pos": st.one_of(st.floats(0.01, 10.0), numbers),
        "angle": st.one_of(st.floats(1.0, 89.0), numbers),
        "small_int": st.one_of(st.integers(1, 6), st.integers(-2, 5000), numbers),
        "rings": st.one_of(st.integers(2, 6), st.integers(-1, 5000), numbers),
        "bool": st.one_of(st.booleans(), wrong_types),
        "name": st.one_of(st.sampled_from(["a", "b", "floor", "ball", "rectangle0", "disk1", "sphere2"]),
                          st.text(max_size=6), wrong_types),
        "string": st.one_of(st.text(max_size=8), wrong_types),
        "size": st.one_of(st.lists(st.floats(0.1, 5.0), min_size=2, max_size=2),
                          st.lists(numbers, min_size=0, max_size=3), huge_array, wrong_types),
        "atten": st.one_of(st.lists(st.floats(0.0, 2.0), min_size=3, max_size=3),
                           st.lists(numbers, min_size=0, max_size=4), wrong_types),
    }[kind]
    return st.one_of(good, good, good, wild)


def typo(key: str):
    return st.sampled_from([key + "s", key[:-1], key.upper(), "_" + key, key.replace("e", "3")])


@st.composite
def table(draw, schema: dict, required: tuple[str, ...] = (), fixed: dict | None = None):
    """A table: some of the schema's keys (required ones mostly present), now and then a typo."""
    out = dict(fixed or {})
    for key, kind in schema.items():
        p_keep = 0.93 if key in required else 0.45
        if draw(st.floats(0, 1)) < p_keep:
            out[key] = draw(value_of(kind) if isinstance(kind, str) else kind)
    if draw(st.integers(0, 11)) == 0 and schema:
        key = draw(st.sampled_from(sorted(schema)))
        out[draw(typo(key))] = draw(numbers)
    return out


BSDF_TYPES = ["lambert", "phong", "modified-phong", "blinn-phong", "normalized-blinn-phong", "blinn-phong-exact",
              "beckmann"]
bsdf = st.one_of(
    st.just({"type": "lambert", "kd": 0.5}),
    table({"kd": "colour", "ks": "colour", "exponent": "pos", "alpha": "pos"},
          fixed={"type": "lambert"}).map(lambda t: t),
    st.builds(lambda t, rest: {"type": t, **rest}, st.sampled_from(BSDF_TYPES + ["cook-torrance", "Lambert"]),
              table({"kd": "colour", "ks": "colour", "exponent": "pos", "alpha": "pos"})),
    wrong_types,
)

CENTRES = [[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.0, -1.0]]
centre = st.one_of(st.sampled_from(CENTRES), value_of("point"))


@st.composite
def shape(draw):
    kind = draw(st.sampled_from(["rectangle", "rectangle", "disk", "sphere", "sphere", "mesh", "cylinder", 7]))
    base = {"name": "name", "bsdf": bsdf}
    if kind == "rectangle":
        schema = base | {"center": centre, "normal": "dir", "tangent": "dir", "size": "size"}
    elif kind == "disk":
        schema = base | {"center": centre, "normal": "dir", "radius": "pos"}
    elif kind == "sphere":
        schema = base | {"center": centre, "radius": "pos"}
    elif kind == "mesh":
        schema = base | {"generator": st.sampled_from(["uv_sphere", "uv_sphere", "icosphere", 3]),
                         "file": st.sampled_from(["missing.obj", "mesh.ply", "", "."]),
                         "center": centre, "radius": "pos", "rings": "rings", "segments": "rings",
                         "shading": st.sampled_from(["flat", "gouraud", "phong", "smooth", ""])}
    else:
        schema = base | {"center": centre, "radius": "pos"}
    t = draw(table(schema, required=("generator",) if kind == "mesh" else ()))
    if kind == "mesh" and "file" in t and draw(st.booleans()):
        t.pop("file")
    return {"type": kind, **t} if draw(st.integers(0, 15)) else t  # type missing now and then


LIGHTS = {
    "point": ({"position": "point", "intensity": "colour", "attenuation": "atten"}, ("position", "intensity")),
    "directional": ({"direction": "dir", "irradiance": "colour"}, ("direction", "irradiance")),
    "spot": ({"position": "point", "target": "point", "intensity": "colour",
              "profile": st.sampled_from(["mitsuba", "cosine", "gaussian"]), "exponent": "pos",
              "cutoff_angle": "angle", "beam_width": "angle", "attenuation": "atten"},
             ("position", "target", "intensity")),
    "area": ({"shape": "name", "radiance": "colour", "samples": "small_int"}, ("shape", "radiance")),
    "ambient": ({"irradiance": "colour"}, ("irradiance",)),
}


@st.composite
def light(draw):
    kind = draw(st.sampled_from(sorted(LIGHTS) + ["laser"]))
    schema, required = LIGHTS.get(kind, ({"position": "point"}, ()))
    return {"type": kind, **draw(table(schema, required))}


@st.composite
def camera(draw):
    t = draw(table({"type": st.sampled_from(["perspective", "orthographic"]), "origin": "point",
                    "target": "point", "up": "dir", "fov": "angle", "width": "small_int", "height": "small_int",
                    "spp": "small_int", "name": "name"}, required=("origin", "target")))
    return t


@st.composite
def probe(draw, shapes: list):
    """A probe: on a generated shape (its centre, or a sphere's top) or anywhere."""
    spots = []
    for s in shapes:
        if not isinstance(s, dict):
            continue
        c = s.get("center", [0.0, 0.0, 0.0])
        if s.get("type") == "sphere" and isinstance(c, list) and len(c) == 3 and isinstance(s.get("radius", 1.0), (int, float)):
            try:
                spots.append([float(c[0]), float(c[1]), float(c[2]) + float(s.get("radius", 1.0))])
            except (TypeError, ValueError):
                pass
        elif s.get("type") in ("rectangle", "disk") and isinstance(c, list):
            spots.append(c)
    position = st.one_of(st.sampled_from(spots), st.sampled_from(spots), value_of("point")) if spots \
        else value_of("point")
    return draw(table({"name": "name", "position": position, "view": "dir",
                       "shape": st.one_of(st.sampled_from([s.get("name", "x") for s in shapes if isinstance(s, dict)]
                                                          or ["x"]), value_of("name"))},
                      required=("position", "view")))


@st.composite
def scene_document(draw) -> str:
    doc: dict = {}
    if draw(st.booleans()):
        doc["name"] = draw(value_of("name"))
    if draw(st.integers(0, 3)) == 0:
        doc["description"] = draw(value_of("string"))
    if draw(st.booleans()):
        doc["checks"] = draw(st.one_of(
            st.lists(st.sampled_from(sorted(CHECKS) + ["inverse-square", "bogus", ""]), max_size=3),
            wrong_types))
    for key, kind in (("shadows", "bool"), ("clamp", "pos")):
        if draw(st.integers(0, 4)) == 0:
            doc[key] = draw(value_of(kind))
    shapes = draw(st.lists(shape(), max_size=3))
    if shapes or draw(st.booleans()):
        doc["shapes"] = shapes if draw(st.integers(0, 20)) else draw(wrong_types)
    lights = draw(st.lists(light(), max_size=3))
    if lights or draw(st.booleans()):
        doc["lights"] = lights
    which = draw(st.integers(0, 4))
    if which in (1, 2):
        doc["camera"] = draw(camera())
    elif which == 3:
        doc["camera"] = draw(st.lists(camera(), max_size=2))
    elif which == 4 and draw(st.booleans()):
        doc["camera"] = draw(wrong_types)
    if draw(st.integers(0, 4)) == 0:
        mode = draw(st.sampled_from(["linear", "exponential", "volumetric"]))
        doc["fog"] = {"mode": mode, **draw(table({"start": "pos", "end": "pos", "density": "pos", "color": "colour"}))}
    if draw(st.booleans()):
        doc["probes"] = draw(st.lists(probe(shapes), max_size=3))
    if draw(st.integers(0, 20)) == 0:
        doc[draw(st.sampled_from(["light", "shape", "cameras", "probe", "Fog"]))] = draw(numbers)
    text = toml_document(doc)
    damage = draw(st.integers(0, 30))
    if damage == 0:
        text += draw(st.sampled_from(["[lights\n", "x = \n", "= 1\n", "name = 'a'\n", "\x00\n", "[[camera]]\nfov = 1\n"]))
    elif damage == 1 and text:
        text = text[: draw(st.integers(0, len(text) - 1))]
    return text



# -- valid scenes, then mutated -----------------------------------------------------------------
# Extreme but *valid* values are where a NaN or Inf would leak out of the arithmetic.
pos_valid = st.one_of(st.floats(0.05, 5.0), st.sampled_from([1e-300, 1e-9, 1e6, 1e300, 1.7e308]))
colour_valid = st.one_of(st.floats(0.0, 4.0), st.sampled_from([0.0, 1e-300, 1e300, 1.7e308]),
                         st.lists(st.floats(0.0, 4.0), min_size=3, max_size=3))
DIRS = [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [0.0, -1.0, 1.0], [1e-300, 0.0, 1e-300], [1e300, 1e300, 1e300],
        [0.0, 0.0, -1.0], [5e-324, 0.0, 0.0]]
dir_valid = st.sampled_from(DIRS)


@st.composite
def valid_bsdf(draw):
    t = draw(st.sampled_from(BSDF_TYPES))
    out = {"type": t}
    if draw(st.booleans()):
        out["kd"] = draw(colour_valid)
    if t != "lambert":
        if draw(st.booleans()):
            out["ks"] = draw(colour_valid)
        if t == "beckmann":
            if draw(st.booleans()):
                out["alpha"] = draw(st.one_of(st.floats(0.01, 2.0), st.sampled_from([1e-300, 1e-9, 1e6, 1e300])))
        elif draw(st.booleans()):
            out["exponent"] = draw(st.one_of(st.floats(0.0, 200.0), st.sampled_from([0.0, 1e6, 1e300, 1.7e308])))
    return out


@st.composite
def valid_scene(draw) -> dict:
    shapes, probes = [], []
    for i in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["rectangle", "disk", "sphere", "mesh"]))
        s = {"type": kind, "name": f"s{i}"}
        if draw(st.booleans()):
            s["bsdf"] = draw(valid_bsdf())
        c = [float(i), 0.0, draw(st.sampled_from([0.0, -0.5, 1e-300]))]
        if kind in ("rectangle", "disk"):
            n = draw(dir_valid)
            s |= {"center": c, "normal": n}
            if kind == "rectangle":
                s["size"] = draw(st.lists(pos_valid, min_size=2, max_size=2))
            else:
                s["radius"] = draw(pos_valid)
            view = draw(st.sampled_from([n, [a + b for a, b in zip(n, [0.1, 0.0, 0.0])]]))
            probes.append({"position": c, "view": view, "shape": s["name"]})
        elif kind == "sphere":
            r = draw(st.sampled_from([0.5, 1.0, 2.0]))
            s |= {"center": c, "radius": r}
            probes.append({"position": [c[0], c[1], c[2] + r], "view": draw(st.sampled_from(DIRS[:3]))})
        else:
            s |= {"generator": "uv_sphere", "center": c, "radius": draw(pos_valid),
                  "rings": draw(st.integers(2, 6)), "segments": draw(st.integers(3, 8)),
                  "shading": draw(st.sampled_from(["flat", "gouraud", "phong"]))}
        shapes.append(s)
    lights = []
    emitters = [s["name"] for s in shapes if s["type"] != "mesh"]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["point", "directional", "spot", "area", "ambient"]))
        if kind == "area" and not emitters:
            kind = "point"
        if kind == "point":
            light = {"type": "point", "position": draw(st.sampled_from([[0.0, -1.0, 3.0], [1e-300, 0.0, 1e-9],
                                                                          [0.0, 0.0, 1e300], [2.0, 2.0, 2.0]])),
                     "intensity": draw(colour_valid)}
            if draw(st.booleans()):
                light["attenuation"] = draw(st.lists(st.sampled_from([0.0, 1.0, 1e-300, 1e300]), min_size=3,
                                                     max_size=3).filter(any))
        elif kind == "directional":
            light = {"type": "directional", "direction": draw(dir_valid), "irradiance": draw(colour_valid)}
        elif kind == "spot":
            cutoff = draw(st.sampled_from([1e-9, 10.0, 45.0, 90.0]))
            light = {"type": "spot", "position": [0.0, 0.0, 4.0], "target": [0.0, 0.0, draw(st.sampled_from([0.0, 3.999999]))],
                     "intensity": draw(colour_valid)}
            if draw(st.booleans()):
                light |= {"profile": "cosine", "exponent": draw(st.sampled_from([0.0, 20.0, 1e300]))}
            else:
                light |= {"cutoff_angle": cutoff, "beam_width": draw(st.sampled_from([0.0, cutoff, cutoff / 2]))}
        elif kind == "area":
            name = draw(st.sampled_from(emitters))
            emitters.remove(name)
            light = {"type": "area", "shape": name, "radiance": draw(colour_valid), "samples": draw(st.integers(1, 4))}
        else:
            light = {"type": "ambient", "irradiance": draw(colour_valid)}
        lights.append(light)
    doc = {"name": "fuzzed", "shapes": shapes, "lights": lights}
    if draw(st.booleans()):
        doc["camera"] = {"origin": draw(st.sampled_from([[0.0, -4.0, 2.0], [3.0, -3.0, 1e-9], [0.0, -1e6, 1.0]])),
                         "target": [0.0, 0.0, 0.0], "fov": draw(st.sampled_from([1e-9, 40.0, 179.0])),
                         "width": draw(st.integers(1, 6)), "height": draw(st.integers(1, 6)), "spp": draw(st.integers(1, 4))}
    if draw(st.booleans()):
        doc["probes"] = probes
    if draw(st.integers(0, 3)) == 0:
        doc["fog"] = draw(st.sampled_from([{"mode": "exponential", "density": 0.1},
                                           {"mode": "exponential", "density": 1e300, "color": 0.5},
                                           {"mode": "linear", "start": 0.0, "end": 1e-300, "color": [1.0, 0.0, 0.0]},
                                           {"mode": "linear", "start": 2.0, "end": 12.0}]))
    if draw(st.integers(0, 3)) == 0:
        doc["clamp"] = draw(pos_valid)
    if draw(st.integers(0, 3)) == 0:
        doc["shadows"] = draw(st.booleans())
    if draw(st.integers(0, 3)) == 0:
        doc["checks"] = ["energy"]
    return doc


def _items(doc: dict, key: str) -> list:
    """doc[key] when it is a list (a mutation may have replaced it by a wild value), else []."""
    value = doc.get(key, [])
    return value if isinstance(value, list) else []


def _tables(doc: dict) -> list[dict]:
    out = [doc]

    def items(key):
        return _items(doc, key)

    for key in ("shapes", "lights", "probes"):
        out += [t for t in items(key) if isinstance(t, dict)]
    out += [t["bsdf"] for t in items("shapes") if isinstance(t, dict) and isinstance(t.get("bsdf"), dict)]
    for key in ("camera", "fog"):
        if isinstance(doc.get(key), dict):
            out.append(doc[key])
    return out


@st.composite
def mutated_scene(draw) -> str:
    doc = draw(valid_scene())
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 1, 2, 3]))):
        t = draw(st.sampled_from(_tables(doc)))
        op = draw(st.integers(0, 5))
        keys = sorted(t)
        if op == 0 and keys:  # a required or optional key goes missing
            t.pop(draw(st.sampled_from(keys)))
        elif op == 1 and keys:  # a typo
            k = draw(st.sampled_from(keys))
            t[draw(typo(k))] = t.pop(k)
        elif op == 2:  # an unknown check
            doc["checks"] = draw(st.lists(st.sampled_from(sorted(CHECKS) + ["bogus", "Images"]), min_size=1, max_size=2))
        elif op == 3 and [p for p in _items(doc, "probes") if isinstance(p, dict)]:  # a probe moved or turned
            pr = draw(st.sampled_from([p for p in _items(doc, "probes") if isinstance(p, dict)]))
            pr[draw(st.sampled_from(["position", "view"]))] = draw(st.sampled_from([[0.0, 0.0, 0.1], [0.0, 0.0, -1.0],
                                                                                      [9.0, 9.0, 9.0]]))
        elif keys:  # a wild value
            t[draw(st.sampled_from(keys))] = draw(st.one_of(numbers, wrong_types, huge_array,
                                                            st.just([0.0, 0.0, 0.0]), st.just([])))
    return toml_document(doc)


TINY = Camera((0.0, -4.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0, 4, 4, 1, "fuzz")


KNOWN_BUGS: dict[str, int] = {}
"""Cases that hit a bug already reported (and pinned by an xfail test below): counted, not failed,
so that the fuzz still catches anything new."""


def known_bug(exc: BaseException, path: Path) -> str | None:
    # both bugs the fuzz found are fixed (their regression tests are below); none are known now
    return None


def check_one_file(path: Path) -> None:
    COUNTS["tried"] += 1
    try:
        _check_one_file(path)
    except (AssertionError, KeyboardInterrupt):
        raise
    except BaseException as exc:
        label = known_bug(exc, path)
        if label is None:
            raise
        KNOWN_BUGS[label] = KNOWN_BUGS.get(label, 0) + 1


def _check_one_file(path: Path) -> None:
    try:
        scene = load_scene(str(path))
    except LightlabError as exc:
        message = str(exc)
        if known_bug(exc, path):
            raise
        COUNTS["refused"] += 1
        assert "\n" not in message, f"multi-line error: {message!r}"
        assert message.startswith(f"{path}: "), f"error does not start with the file path: {message!r}"
        return
    COUNTS["loaded"] += 1
    renderer = Renderer(scene)
    for r in renderer.probes():
        COUNTS["probes"] += 1
        assert np.all(np.isfinite(r.E)) and np.all(np.isfinite(r.L)), f"probe {r.name}: E={r.E} L={r.L}"
    cams = [dataclasses.replace(c, width=4, height=4, spp=1) for c in scene.cameras] or [TINY]
    for cam in cams[:2]:
        image = renderer.render(cam, 1)
        assert image.radiance.shape == (4, 4, 3)
        assert np.all(np.isfinite(image.radiance)), f"camera {cam.name}: non-finite pixels"
        COUNTS["rendered"] += 1


@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
@given(st.one_of(mutated_scene(), mutated_scene(), scene_document()))
def test_generated_scene_files_load_or_fail_in_one_line(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.toml"
        path.write_text(text, encoding="utf-8")
        with np.errstate(all="ignore"):  # a NaN must show up in the values, not only as a warning
            check_one_file(path)


def test_fuzz_case_count():
    """Runs after the property test (file order): reports how many files were tried."""
    n = COUNTS["tried"]
    summary = (f"fuzz: {n} scene files tried ({COUNTS['loaded']} loaded, {COUNTS['refused']} refused in one line; "
               f"{COUNTS['rendered']} tiny renders, {COUNTS['probes']} probes evaluated; known bugs hit: "
               f"{KNOWN_BUGS or 'none'})")
    warnings.warn(summary, FuzzCount)
    print(summary)
    if n == 0:
        pytest.skip("the property test did not run in this session (run the whole file)")
    assert n >= MAX_EXAMPLES, summary
    assert COUNTS["loaded"] >= 10, f"the grammar produces too few valid scenes to exercise the renderer: {summary}"


# -- bugs the fuzz found, pinned ------------------------------------------------------------------

LIT = """
[[lights]]
type = "point"
position = [0.0, -1.0, 3.0]
intensity = 1.0
"""


def test_tiny_uv_sphere_radius_error_names_the_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(LIT + '[[shapes]]\ntype = "mesh"\ngenerator = "uv_sphere"\nradius = 1e-300\n')
    with pytest.raises(LightlabError) as info:
        load_scene(str(path))
    assert str(info.value).startswith(f"{path}: shapes[0]")


def test_huge_disk_renders_finite(tmp_path):
    path = tmp_path / "disk.toml"
    path.write_text(LIT + '[[shapes]]\ntype = "disk"\nradius = 1e300\n'
                    '[camera]\norigin = [0.0, -4.0, 2.0]\ntarget = [0.0, 0.0, 0.0]\nwidth = 4\nheight = 4\n')
    try:
        scene = load_scene(str(path))
    except LightlabError as exc:  # refusing it in one line would be a fix too
        assert str(exc).startswith(f"{path}: ") and "\n" not in str(exc)
        return
    image = Renderer(scene).render(scene.cameras[0], 1)
    assert np.all(np.isfinite(image.radiance))
