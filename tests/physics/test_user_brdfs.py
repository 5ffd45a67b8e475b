"""Tests of :mod:`lightlab.physics.brdfs.user` (loading user BRDFs by spec, parameters, the wrapper, every
user mistake as one line) and :mod:`lightlab.testing` (the assertions users import).

Fixtures: tests/user_brdfs/brdf_lobes.py (BRDFs that work, some planted to fail a check) and
tests/user_brdfs/brdf_broken.py (BRDFs that fail to load or evaluate). Files that cannot even be
imported (syntax and import errors) are written to a temporary folder by the tests themselves, so
that pytest's doctest collection never imports them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lightlab.physics.brdfs import make_brdf
from lightlab.physics.arrays import NUMPY, vec3
from lightlab.physics.brdfs.blinn_phong import BlinnPhong
from lightlab.physics.brdfs.user import UserBRDF, load_brdf, parse_params, parse_value, wrap_brdf
from lightlab.checks.energy.engine import analyse_brdf, directional_albedo
from lightlab.errors import LightlabError
from lightlab.testing import assert_energy_conserving, assert_positive, assert_reciprocal

HERE = Path(__file__).resolve().parents[1]
LOBES = HERE / "user_brdfs" / "brdf_lobes.py"
BROKEN = HERE / "user_brdfs" / "brdf_broken.py"


def spec(path: Path, cls: str) -> str:
    return f"{path}:{cls}"


def line_of(path: Path, marker: str) -> int:
    """1-based line of the first line of ``path`` containing ``marker``."""
    return next(i for i, text in enumerate(path.read_text().splitlines(), 1) if marker in text)


def load_error(s: str, params: dict | None = None, **kw) -> str:
    """The message of the LightlabError that loading raises; asserted to be one line naming the spec."""
    with pytest.raises(LightlabError) as exc:
        load_brdf(s, params or {}, **kw)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


class TestParameters:
    @pytest.mark.parametrize("text,value", [("1e6", 1e6), ("-0.5", -0.5), (" 32 ", 32.0), ("0.1,0.2,0.3", (0.1, 0.2, 0.3)),
                                            ("0.1, 0.2 , 0.3", (0.1, 0.2, 0.3)), ("rough", "rough"), (2.0, 2.0)])
    def test_parse_value(self, text, value):
        assert parse_value(text) == value

    def test_parse_value_bad_list(self):
        with pytest.raises(LightlabError, match="parameter value '1,two': expected a number or comma-separated numbers"):
            parse_value("1,two")

    def test_parse_params(self):
        assert parse_params(["exponent=1e6", "kd = 0.1,0.2,0.3"]) == {"exponent": "1e6", "kd": "0.1,0.2,0.3"}
        with pytest.raises(LightlabError, match="--param 'x': expected name=value"):
            parse_params(["x"])
        with pytest.raises(LightlabError, match="--param kd given twice"):
            parse_params(["kd=1", "kd=2"])


class TestBuiltins:
    def test_builtin_by_name(self):
        b = load_brdf("blinn-phong", {"exponent": "1e6", "kd": "0.1,0.2,0.3", "ks": "0.5"})
        assert isinstance(b, BlinnPhong)
        assert b.exponent == 1e6 and b.kd == (0.1, 0.2, 0.3) and b.ks == (0.5, 0.5, 0.5)

    def test_every_specular_builtin_takes_kd_and_ks(self):
        for name in ("phong", "modified-phong", "blinn-phong", "normalized-blinn-phong", "blinn-phong-exact", "beckmann"):
            b = load_brdf(name, {"kd": "0.25", "ks": "0.5,0.6,0.7"})
            assert b.kd == (0.25,) * 3 and b.ks == (0.5, 0.6, 0.7)

    @pytest.mark.parametrize("params,message", [
        ({"exponent": "3"}, "lambert: unknown parameter 'exponent' (allowed: kd, ks)"),
        ({"kd": "-1"}, "lambert: kd must be finite and >= 0, got -1.0"),
        ({"kd": "red"}, "lambert: kd must be a number or an RGB triple, got 'red'"),
        ({"kd": "0.1,0.2"}, "lambert: kd must be a number or an RGB triple, got 2 values"),
    ])
    def test_builtin_errors(self, params, message):
        assert load_error("lambert", params) == message

    def test_unknown_name(self):
        msg = load_error("glossy")
        assert msg.startswith("unknown BRDF 'glossy' (built-in: lambert, phong,")
        assert "path/to/file.py:ClassName or package.module:ClassName" in msg


class TestLoading:
    def test_file_spec(self):
        s = spec(LOBES, "ScaledModifiedPhong")
        b = load_brdf(s, {"exponent": "1e3", "scale": "1"})
        assert isinstance(b, UserBRDF)
        assert b.name == s and b.params == {"exponent": 1000.0, "scale": 1.0}
        assert b.impl.m == 1000.0 and b.channels == 1 and b.is_achromatic

    def test_module_spec(self, monkeypatch):
        monkeypatch.syspath_prepend(str(HERE))
        b = load_brdf("user_brdfs.brdf_lobes:RGBPhong", {"kd": "0.1,0.2,0.3"})
        assert b.channels == 3 and not b.is_achromatic
        assert tuple(b.impl.kd) == (0.1, 0.2, 0.3)

    def test_missing_file(self):
        assert load_error("no/such/brdf.py:Foo") == "no/such/brdf.py:Foo: no such file no/such/brdf.py"

    def test_syntax_error_names_file_and_line(self, tmp_path):
        f = tmp_path / "bad_syntax.py"
        f.write_text("import numpy as np\n\nclass Foo:\n    def eval(self, wi, wo)\n        return wi\n")
        msg = load_error(spec(f, "Foo"))
        assert msg.startswith(f"{f}:Foo: syntax error at bad_syntax.py:4: ")

    def test_import_error_names_file_and_line(self, tmp_path):
        f = tmp_path / "bad_import.py"
        f.write_text("import math\nimport lightlab_no_such_module\n")
        msg = load_error(spec(f, "Foo"))
        assert msg == (f"{f}:Foo: importing {f} failed: ModuleNotFoundError: No module named "
                       "'lightlab_no_such_module' (bad_import.py:2)")

    def test_missing_module(self):
        assert load_error("lightlab_no_such_pkg.brdfs:Foo") == "lightlab_no_such_pkg.brdfs:Foo: no module named 'lightlab_no_such_pkg'"

    def test_missing_class_lists_the_classes(self):
        msg = load_error(spec(LOBES, "Missing"))
        assert msg.startswith(f"{LOBES}:Missing: no class 'Missing' in {LOBES} (defined: BuiltinDelegate, GrazingGain, ")

    def test_not_a_class(self):
        assert load_error(spec(LOBES, "_mirror_cos")).endswith("'_mirror_cos' is a function, not a class")

    def test_constructor_rejects_parameter(self):
        msg = load_error(spec(LOBES, "ScaledModifiedPhong"), {"exponent": "10", "roughness": "0.3"})
        assert msg.startswith(f"{LOBES}:ScaledModifiedPhong: ScaledModifiedPhong(exponent=10.0, roughness=0.3) rejected its parameters: ")
        assert "unexpected keyword argument 'roughness'" in msg

    def test_constructor_raises(self):
        msg = load_error(spec(BROKEN, "StrictInit"), {"exponent": "-1"})
        line = line_of(BROKEN, "raise ValueError(f\"exponent must be >= 0")
        assert msg == (f"{BROKEN}:StrictInit: StrictInit(exponent=-1.0) raised ValueError: exponent must be >= 0, "
                       f"got -1.0 (brdf_broken.py:{line})")

    def test_no_eval(self):
        assert load_error(spec(BROKEN, "NoEval")) == f"{BROKEN}:NoEval: NoEval has no eval(wi, wo) method"


class TestEvalFailures:
    def test_eval_raising(self):
        line = line_of(BROKEN, "the line the message must name")
        assert load_error(spec(BROKEN, "Raising")) == (
            f"{BROKEN}:Raising: eval raised ValueError: this BRDF refuses to evaluate (brdf_broken.py:{line})")

    def test_eval_nan_names_the_pair(self):
        msg = load_error(spec(BROKEN, "NaNBelow"), {"theta_deg": "70"})
        assert msg.startswith(f"{BROKEN}:NaNBelow: eval returned nan at wi = (theta ")
        theta_o = float(msg.split("wo = (theta ")[1].split(" deg")[0])
        assert theta_o > 70.0

    def test_wrong_shape(self):
        assert load_error(spec(BROKEN, "WrongShape")) == (
            f"{BROKEN}:WrongShape: eval returned shape (256, 2) for 256 direction pairs; expected (256,) or (256, 3)")
        assert load_error(spec(BROKEN, "ScalarOutput")).endswith("eval returned shape () for 256 direction pairs; expected (256,) or (256, 3)")

    def test_too_slow(self):
        s = spec(BROKEN, "Slow")
        msg = load_error(s, {"seconds_per_pair": "2e-6"}, time_limit_s=1.0)
        assert msg.startswith(f"{s}: eval is too slow: ")
        assert "over the limit of 1 s" in msg
        assert load_brdf(s, {"seconds_per_pair": "2e-6"}, time_limit_s=None).name == s  # no probe

    def test_hint_failures_are_errors(self):
        class BadAxis:
            def eval(self, wi, wo):
                return np.full(len(wi), 0.1)

            def lobe_axis(self, wi):
                return np.zeros((len(wi), 2))

        b = wrap_brdf(BadAxis())
        with pytest.raises(LightlabError, match=r"^BadAxis: lobe_axis returned shape \(1, 2\) for 1 directions; expected \(1, 3\)$"):
            directional_albedo(b, 0.2)


class TestWrapper:
    def test_eval_interface(self):
        b = load_brdf(spec(LOBES, "ScaledModifiedPhong"), {"exponent": "10", "scale": "1"})
        wi = np.array([0.6, 0.0, 0.8])
        f = b.eval(wi, np.array([[-0.6, 0.0, 0.8], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.6, -0.8]]))
        assert f.shape == (4, 3)
        np.testing.assert_allclose(f[0], 12 / (2 * math.pi))  # mirror direction: (m + 2) / (2 pi)
        assert np.all(f[2:] == 0.0)  # on or below the horizon
        assert b.eval_grey(np.zeros((2, 5, 3)) + [0, 0, 1.0], [0, 0, 1.0]).shape == (2, 5)

    def test_raw_objects_are_wrapped(self):
        class Lambertian:
            def eval(self, wi, wo):
                return np.full(wi.shape[0], 0.9 / math.pi)

        r = analyse_brdf(Lambertian(), [0.0, 89.9])
        assert r.brdf == "Lambertian" and r.verdict == "conserving"
        np.testing.assert_allclose(r.albedo, [0.9, 0.9], rtol=0, atol=1e-12)

    def test_spec_strings_are_loaded(self):
        r = analyse_brdf(spec(LOBES, "RGBPhong"), [0.0])
        assert r.brdf == spec(LOBES, "RGBPhong")
        np.testing.assert_allclose(r.albedo[0], [0.6, 0.6, 0.6], rtol=0, atol=1e-7)


class TestTestingHelpers:
    def test_energy_pass(self):
        assert_energy_conserving(make_brdf("modified-phong", exponent=1e6))
        assert_energy_conserving(make_brdf("beckmann", alpha=1e-3))
        assert_energy_conserving(spec(LOBES, "GrazingGain"), angles_deg=[0, 30, 60])  # the gain is at 85 deg

    def test_energy_fail_names_angle_and_excess(self):
        b = load_brdf(spec(LOBES, "ScaledModifiedPhong"), {"scale": "1.05"})
        with pytest.raises(AssertionError) as exc:
            assert_energy_conserving(b)
        msg = str(exc.value)
        # the class and its parameters first, then where it came from (issue 16)
        assert msg.startswith(f"ScaledModifiedPhong(scale=1.05) from {LOBES}:ScaledModifiedPhong gains energy: "
                              "directional albedo 1.05 at theta_i = 0 deg exceeds 1 by 0.05 ")
        with pytest.raises(AssertionError, match=r"gains energy: directional albedo 1\.2 at theta_i = 85 deg exceeds 1 by 0\.2 "):
            assert_energy_conserving(load_brdf(spec(LOBES, "GrazingGain"), {}))

    def test_energy_tolerance_and_channel(self):
        b = load_brdf(spec(LOBES, "ScaledModifiedPhong"), {"scale": "1.0000005"})
        assert_energy_conserving(b, tolerance=1e-6)
        with pytest.raises(AssertionError, match="exceeds 1 by 5e-07"):
            assert_energy_conserving(b, tolerance=1e-7)
        rgb = load_brdf(spec(LOBES, "RGBPhong"), {"kd": "0.2,0.1,0.1", "ks": "0.9,0.5,0.5"})
        with pytest.raises(AssertionError, match=r"albedo 1\.1 at theta_i = 0 deg \(R channel\) exceeds 1 by 0\.1 "):
            assert_energy_conserving(rgb)

    def test_reciprocal(self):
        assert_reciprocal(make_brdf("blinn-phong", exponent=1e6, kd=0.2))
        with pytest.raises(AssertionError) as exc:
            assert_reciprocal(spec(LOBES, "NonReciprocal"))
        msg = str(exc.value)
        assert msg.startswith(f"NonReciprocal() from {LOBES}:NonReciprocal is not reciprocal: |f(wi, wo) - f(wo, wi)| / max(f) = 0.665 > tolerance 1e-09 at wi = (theta ")
        assert "theta 3.58" in msg and "theta 89.88" in msg

    def test_positive(self):
        assert_positive(make_brdf("beckmann", alpha=0.5, kd=(0.1, 0.0, 0.3)))
        with pytest.raises(AssertionError) as exc:
            assert_positive(spec(LOBES, "NegativeDip"))
        msg = str(exc.value)
        assert msg.startswith(f"NegativeDip() from {LOBES}:NegativeDip is negative: f = -0.157912 1/sr at wi = (theta ")
        assert "wo = (theta 89.88" in msg


# ---------------------------------------------------------------------------------------------
# The portable protocol: methods written against the array namespace xp (tests/user_brdfs/ggx.py)
# ---------------------------------------------------------------------------------------------
GGX_FILE = HERE / "user_brdfs" / "ggx.py"

GGX_RTOL = 1e-12
"""The fixture's eval against the closed form written below: the same float64 formula in another
arrangement (tan^2 instead of cos^2), rounding only."""


def ggx_closed_form(alpha: float, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """GGX with separable Smith masking and F = 1, written from Walter et al. 2007 in tangent form:
    D = 1 / (pi alpha^2 cos^4 theta_h (1 + tan^2 theta_h / alpha^2)^2),
    G1 = 2 / (1 + sqrt(1 + alpha^2 tan^2 theta)), f = D G1 G1 / (4 cos_i cos_o)."""
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    ch = h[:, 2]
    tan2_h = (1.0 - ch * ch) / (ch * ch)
    D = 1.0 / (math.pi * alpha**2 * ch**4 * (1.0 + tan2_h / alpha**2) ** 2)

    def G1(c):
        return 2.0 / (1.0 + np.sqrt(1.0 + alpha**2 * (1.0 - c * c) / (c * c)))

    return D * G1(wi[:, 2]) * G1(wo[:, 2]) / (4.0 * wi[:, 2] * wo[:, 2])


def direction(theta_deg, phi_deg=0.0) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack(np.broadcast_arrays(np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)), axis=-1)


class TestPortable:
    def test_ggx_matches_its_closed_form_over_a_sweep(self):
        b = load_brdf(spec(GGX_FILE, "GGX"), {"alpha": "0.3"})
        assert isinstance(b, UserBRDF) and b.takes_xp and b.samples_with_xp and b.numpy_only is None
        ti, to, po = np.meshgrid([0.0, 20.0, 45.0, 70.0, 89.0], [1.0, 30.0, 60.0, 85.0], [0.0, 90.0, 180.0])
        wi, wo = direction(ti.ravel()), direction(to.ravel(), po.ravel())
        np.testing.assert_allclose(b.eval(wi, wo)[:, 1], ggx_closed_form(0.3, wi, wo), rtol=GGX_RTOL)
        assert b.is_achromatic

    def test_float32_mode_hands_float32(self):
        b = load_brdf(spec(GGX_FILE, "GGX"), {"alpha": 0.5})
        wi, wo = direction(np.array([10.0, 50.0])), direction(np.array([40.0, 20.0]), 180.0)
        f32 = b.eval(wi, wo, dtype=np.float32)
        assert f32.dtype == np.float32
        np.testing.assert_allclose(f32[:, 0], ggx_closed_form(0.5, wi, wo), rtol=1e-6)

    def test_albedo_at_normal_incidence(self):
        """rho(0) = 2 pi int f cos_o sin_o d theta_o with h at theta_o / 2 (the BRDF is isotropic):
        a 1-D Gauss-Legendre integral of the closed form, independent of the energy engine."""
        b = load_brdf(spec(GGX_FILE, "GGX"), {"alpha": 0.3})
        x, w = np.polynomial.legendre.leggauss(400)
        t = 0.25 * math.pi * (x + 1.0)  # [0, pi/2]
        wo = direction(np.degrees(t))
        wi = np.broadcast_to([0.0, 0.0, 1.0], wo.shape)
        f = ggx_closed_form(0.3, wi, wo)
        expected = 2.0 * math.pi * float(np.sum(w * 0.25 * math.pi * f * np.cos(t) * np.sin(t)))
        albedo, _ = directional_albedo(b, 0.0)
        assert abs(float(np.max(albedo)) - expected) < 1e-6

    @pytest.mark.parametrize("theta_i", [0.0, 60.0])
    def test_sample_follows_pdf(self, theta_i):
        """Sampling and pdf agree: the fraction of samples above the horizon and the mean of cos theta_o
        over them equal the integrals of pdf and pdf cos over the hemisphere (2-D Gauss quadrature in
        the test), within 4.5 standard errors of the Monte Carlo means."""
        b = load_brdf(spec(GGX_FILE, "GGX"), {"alpha": 0.3})
        impl = b.impl
        n = 200_000
        rng = np.random.default_rng(1)
        wi = np.broadcast_to(direction(theta_i), (n, 3))
        wo = b.sample(rng.random(n), rng.random(n), wi)
        above = wo[:, 2] > 0
        # quadrature of pdf over the upper hemisphere, panels fine near the lobe (theta_o, phi_o)
        xt, wt = np.polynomial.legendre.leggauss(200)
        xp_, wp = np.polynomial.legendre.leggauss(200)
        t = 0.25 * math.pi * (xt + 1.0)
        p = math.pi * (xp_ + 1.0)
        T, P = np.meshgrid(t, p, indexing="ij")
        W = np.outer(wt * 0.25 * math.pi, wp * math.pi) * np.sin(T)
        d = direction(np.degrees(T.ravel()), np.degrees(P.ravel()))
        pdf = impl.pdf(vec3(np.broadcast_to(direction(theta_i), d.shape)), vec3(d), NUMPY).reshape(T.shape)
        mass = float(np.sum(W * pdf))
        mean_cos = float(np.sum(W * pdf * np.cos(T))) / mass
        frac = above.mean()
        assert abs(frac - mass) < 4.5 * math.sqrt(mass * (1 - mass) / n) + 1e-4
        c = wo[above, 2]
        assert abs(c.mean() - mean_cos) < 4.5 * c.std() / math.sqrt(c.size) + 1e-4
        if theta_i == 0.0:  # wo = 2 (n.h) h - n is above the horizon iff theta_h < 45 deg: tan^2 < 1,
            assert abs(mass - 1.0 / (1.0 + 0.3**2)) < 1e-6  # u1 < 1 / (1 + alpha^2)

    def test_numpy_only_reason(self):
        b = load_brdf(spec(LOBES, "ScaledModifiedPhong"))
        assert not b.takes_xp and not b.samples_with_xp
        assert b.numpy_only == (f"user BRDF {spec(LOBES, 'ScaledModifiedPhong')} is numpy-only (its eval does not take "
                                "the array namespace xp), so Mitsuba cannot run it")

    def test_portable_rgb_and_constant(self):
        class RGB:
            def eval(self, wi, wo, xp=None):
                return (0.1 + 0.0 * wi.z, 0.2 + 0.0 * wo.z, 0.3)

        class Constant:
            def eval(self, wi, wo, xp=None):
                return 0.5 / math.pi

        f = wrap_brdf(RGB()).eval([0.0, 0.0, 1.0], [0.6, 0.0, 0.8])
        assert f.tolist() == [0.1, 0.2, 0.3]
        g = wrap_brdf(Constant())
        assert g.is_achromatic and g.eval([0.0, 0.0, 1.0], [0.6, 0.0, 0.8]).tolist() == [0.5 / math.pi] * 3

    def test_base_folder_for_relative_specs(self, tmp_path, monkeypatch):
        (tmp_path / "brdfs").mkdir()
        (tmp_path / "brdfs" / "g.py").write_bytes(GGX_FILE.read_bytes())
        monkeypatch.chdir(HERE)
        b = load_brdf("brdfs/g.py:GGX", {}, base=tmp_path)
        assert b.name == "brdfs/g.py:GGX" and b.files == (str((tmp_path / "brdfs" / "g.py").resolve()),)
        assert "no such file" in load_error("brdfs/g.py:GGX", {})  # without base: the current folder
