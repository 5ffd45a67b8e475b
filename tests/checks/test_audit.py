"""The sampling audit (lightlab.checks.audit) on user BRDFs: correct samplers pass at every
incidence and for several seeds, each planted sampling bug fails the test it should, the
chi-square statistic and expected counts agree with an independent computation for uniform
sampling, and every user mistake is one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lightlab.checks.audit import (
    INCIDENCES_DEG,
    SIGNIFICANCE,
    STATISTICAL_TESTS,
    TESTS,
    WEIGHT_RTOL,
    audit_brdf,
    format_number,
    sampled_brdf,
    verdict_line,
)
from lightlab.checks.compare import sidak_alpha
from lightlab.checks.sampling import HemisphereGrid, chi2_sf
from lightlab.errors import LightlabError
from lightlab.physics.brdfs import make_brdf
from lightlab.physics.brdfs.user import load_brdf, wrap_brdf

SAMPLING = Path(__file__).resolve().parents[1] / "user_brdfs" / "brdf_sampling.py"

FAULT_SAMPLES = 200_000
"""Samples per incidence for the planted faults: each fails its test by a factor > 20 in z (or
p < 1e-30) at 1e6 samples (measured), so a fifth of that still fails them by far."""


def brdf(name: str, **params):
    return load_brdf(f"{SAMPLING}:{name}", params)


@pytest.fixture(scope="module")
def ggx_audit():
    return audit_brdf(brdf("GGXVisible"))


# ---------------------------------------------------------------------------------------------
# Correct samplers pass
# ---------------------------------------------------------------------------------------------
def test_correct_ggx_passes_every_test_at_every_incidence(ggx_audit):
    a = ggx_audit
    assert a.passed, verdict_line([a], "audit")
    assert [i.theta_deg for i in a.incidences] == list(INCIDENCES_DEG)
    assert all([t.test for t in i.tests] == ["chi2", "pdf_integral", "pdf_support", "mean_weight"]
               for i in a.incidences)
    assert a.tests_run == 16 and a.family == 12
    # VNDF sampling of GGX loses samples below the horizon, and its pdf says exactly how many
    for i in a.incidences:
        assert 0.04 < i.failed_fraction < 0.1
        assert abs(i.pdf_integral - (1 - i.failed_fraction)) < 5 * math.sqrt(i.failed_fraction / i.samples)


@pytest.mark.parametrize("name,params", [("PhongLobe", {}), ("PhongLobe", {"exponent": 200.0}),
                                         ("CosineHemisphere", {}), ("UniformHemisphere", {}),
                                         ("GGXVisible", {"alpha": 0.7})])
def test_other_correct_samplers_pass(name, params):
    a = audit_brdf(brdf(name, **params), samples=400_000)
    assert a.passed, verdict_line([a], "audit")


def test_a_portable_user_brdf_is_audited():
    """The portable protocol (sample and pdf taking the namespace xp, directions as Vec3):
    tests/user_brdfs/ggx.py's GGX, sampled from D(h) cos(theta_h)."""
    a = audit_brdf(load_brdf(f"{SAMPLING.parent / 'ggx.py'}:GGX", {"alpha": "0.3"}), samples=300_000)
    assert a.passed, verdict_line([a], "audit")
    assert 0.3 < a.incidences[-1].failed_fraction < 0.45  # D-sampling loses more at grazing than VNDF


def test_a_lobe_cut_by_the_horizon_passes_with_its_failures_counted():
    """The Phong lobe at 80 degrees: a fifth of its samples fall below the horizon (failed), and
    the pdf integrates to what remains."""
    a = audit_brdf(brdf("PhongLobe"), angles_deg=(80.0,), samples=400_000)
    i = a.incidences[0]
    assert a.passed and 0.2 < i.failed_fraction < 0.23
    assert i.pdf_integral == pytest.approx(1 - i.failed_fraction, abs=5 * math.sqrt(0.22 * 0.78 / 400_000))


def test_false_positives_are_controlled_over_seeds():
    """Each run is one family of statistical tests at SIGNIFICANCE = 0.01 (Sidak), so a correct
    sampler fails a run with probability at most 1 %, and five seeds all pass with probability at
    least 0.99^5 = 95 %. The seeds are fixed: the outcome is deterministic (not flaky); a failure
    here means a regression (or a 1-in-20 draw, then visible at once in its p-values)."""
    for seed in (1, 2, 3, 4, 5):
        a = audit_brdf(brdf("GGXVisible"), samples=200_000, seed=seed)
        assert a.passed, f"seed {seed}: {verdict_line([a], 'audit')}"
    assert a.alpha == pytest.approx(sidak_alpha(SIGNIFICANCE, len(STATISTICAL_TESTS) * len(INCIDENCES_DEG)))


def test_chi_square_p_values_are_calibrated_under_the_null():
    """The null distribution is right: over 40 seeds, the chi-square p-values of a correct
    sampler are uniform (their mean is 1/2 within 4.5 standard errors of sqrt(1/12/40); at most
    12 below 0.1, where Binomial(40, 0.1) exceeds 12 with probability 2e-4)."""
    grid = HemisphereGrid(rows=10, columns=20)  # 200 cells, 100 expected samples each
    p = [audit_brdf(brdf("CosineHemisphere"), angles_deg=(0.0,), samples=20_000, seed=s, grid=grid).incidences[0].chi2.p_value
         for s in range(40)]
    assert abs(np.mean(p) - 0.5) < 4.5 * math.sqrt(1 / 12 / 40)
    assert sum(x < 0.1 for x in p) <= 12


# ---------------------------------------------------------------------------------------------
# Independent computations
# ---------------------------------------------------------------------------------------------
def test_uniform_sampling_chi_square_from_first_principles():
    """Uniform hemisphere sampling: every equal-area cell expects N / cells samples (closed form);
    the histogram and Pearson's statistic computed here from the same PCG64 draws (the audit's
    documented stream) equal the audit's."""
    n, seed = 100_000, 7
    grid = HemisphereGrid(rows=20, columns=40)  # 800 cells, 125 expected each: no pooling
    a = audit_brdf(brdf("UniformHemisphere"), angles_deg=(30.0,), samples=n, seed=seed, grid=grid)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(0, 0))))
    u = rng.random((n, 2))
    z, phi = u[:, 0], 2 * math.pi * u[:, 1]  # the fixture's sampler: z = u1, phi = 2 pi u2
    phi = np.arctan2(np.sin(phi), np.cos(phi))
    h, _, _ = np.histogram2d(z, phi, bins=[20, 40], range=[[0, 1], [-math.pi, math.pi]])
    expected = n / 800
    stat = float(((h - expected) ** 2 / expected).sum())
    chi = a.incidences[0].chi2
    assert chi.statistic == pytest.approx(stat, rel=1e-9)
    assert chi.dof == 799 and chi.pooled_in == 0
    assert chi.p_value == pytest.approx(chi2_sf(stat, 799), rel=1e-12)
    assert a.incidences[0].pdf_integral == pytest.approx(1.0, rel=1e-12)
    assert a.incidences[0].mean_weight[0] == pytest.approx(0.8, abs=5 * 0.8 / math.sqrt(3 * n))


def test_mean_weight_matches_the_albedo_of_a_cosine_sampler_exactly():
    """Perfect importance sampling (Lambert by the cosine): every weight is kd."""
    a = audit_brdf(brdf("CosineHemisphere", kd=0.6), angles_deg=(0.0, 80.0), samples=50_000)
    for i in a.incidences:
        assert i.mean_weight[0] == pytest.approx(0.6, rel=1e-13) and i.weight_sd[0] < 1e-12


def test_the_swap_is_observable():
    """The reference's pdf is not symmetric in (wi, wo), so pdf(wo, wi) is a different function."""
    b = brdf("GGXVisible").impl
    wi = np.array([[math.sin(1.0), 0.0, math.cos(1.0)]] * 3)
    wo = np.array([[-0.3, 0.1, math.sqrt(0.9)], [0.0, 0.0, 1.0], [-0.8, 0.0, 0.6]])
    assert np.all(np.abs(b.pdf(wi, wo) / b.pdf(wo, wi) - 1) > 0.05)


# ---------------------------------------------------------------------------------------------
# Planted faults fail
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,test", [
    ("GGXMissingJacobian", "chi2"),        # (a) the reflection's Jacobian 1 / (4 wo.h) forgotten
    ("PhongWrongNormalisation", "pdf_integral"),  # (a) the pdf normalised for the wrong exponent
    ("GGXSwappedPdf", "chi2"),             # (b) pdf(wo, wi) in place of pdf(wi, wo)
    ("GGXScaledPdf", "pdf_integral"),      # (c) a pdf integrating to 0.9 of the truth
])
def test_planted_faults_fail_the_test_they_should(name, test):
    a = audit_brdf(brdf(name), samples=FAULT_SAMPLES)
    assert not a.passed
    failing = {t.test for _, t in a.failures()}
    assert test in failing
    assert all(i.test(test).passed is False for i in a.incidences), f"{test} must fail at every incidence"
    line = verdict_line([a], "audit")
    assert line.startswith("audit: FAIL: ") and "\n" not in line
    assert f"{TESTS[test]} failed 4 of 4 (worst: theta_i " in line and " deg" in line


def test_a_scaled_pdf_fails_only_what_it_breaks():
    """A pdf scaled by 0.9 has the right shape: chi-square passes, the integral and the mean
    weight fail."""
    a = audit_brdf(brdf("GGXScaledPdf"), samples=FAULT_SAMPLES)
    assert {t.test for _, t in a.failures()} == {"pdf_integral", "mean_weight"}
    for i in a.incidences:
        assert i.pdf_integral == pytest.approx(0.9 * (1 - i.failed_fraction), abs=0.01)


def test_the_worst_chi_square_cell_is_named_in_degrees():
    a = audit_brdf(brdf("GGXSwappedPdf"), angles_deg=(60.0,), samples=FAULT_SAMPLES)
    t = a.incidences[0].test("chi2")
    theta, phi = t.worst_deg
    assert 0 <= theta <= 90 and 0 <= phi < 360
    assert f"worst cell theta_o {format_number(theta)} deg, phi_o {format_number(phi)} deg: " in t.detail
    # the centre named (degrees) lies in the cell the statistic found worst
    grid = a.grid
    row = math.floor(math.cos(math.radians(theta)) * grid.rows)
    col = math.floor((phi + 180) % 360 / 360 * grid.columns)  # the grid counts phi from -180 deg
    assert a.incidences[0].chi2.worst_cell == row * grid.columns + col


def test_a_pdf_that_is_zero_where_samples_land_fails_support():
    class Hole:
        """Uniform sampling, but a pdf that is 0 in the quarter of directions with x, y > 0."""

        def eval(self, wi, wo):
            return np.full(len(wi), 0.5 / math.pi)

        def sample(self, u1, u2, wi):
            r, phi = np.sqrt(1 - u1 * u1), 2 * math.pi * u2
            return np.stack([r * np.cos(phi), r * np.sin(phi), u1], axis=-1)

        def pdf(self, wi, wo):
            return np.where((wo[:, 0] > 0) & (wo[:, 1] > 0), 0.0, 2 / (3 * math.pi))

    a = audit_brdf(wrap_brdf(Hole()), angles_deg=(0.0,), samples=50_000)
    i = a.incidences[0]
    assert not i.test("pdf_support").passed and "sampled directions where f > 0" in i.test("pdf_support").detail
    assert not i.test("chi2").passed and i.chi2.zero_support > 0


def test_a_negative_pdf_fails_support():
    class Negative:
        def eval(self, wi, wo):
            return np.full(len(wi), 0.5 / math.pi)

        def sample(self, u1, u2, wi):
            r, phi = np.sqrt(u1), 2 * math.pi * u2
            return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], axis=-1)

        def pdf(self, wi, wo):
            return wo[:, 2] / math.pi - 0.01

    i = audit_brdf(wrap_brdf(Negative()), angles_deg=(0.0,), samples=20_000).incidences[0]
    assert not i.test("pdf_support").passed and "< 0 at theta_o" in i.test("pdf_support").detail


class WeightedCosine:
    """A sampler that returns (wo, weight), as Mitsuba's does, with a weight off by ``error``."""

    name = "weighted-cosine"

    def __init__(self, error=0.0):
        self.error = error

    def eval(self, wi, wo):
        return np.where((wo[:, 2] > 0)[:, None], np.full((len(wi), 3), 0.7 / math.pi), 0.0)

    def sample(self, u1, u2, wi):
        r, phi = np.sqrt(u1), 2 * math.pi * u2
        wo = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], axis=-1)
        return wo, np.full((len(wi), 3), 0.7 * (1 + self.error))

    def pdf(self, wi, wo):
        return np.maximum(wo[:, 2], 0.0) / math.pi


def test_returned_weights_are_checked_against_eval_over_pdf():
    ok = audit_brdf(WeightedCosine(), angles_deg=(0.0,), samples=20_000)
    assert ok.passed and ok.returns_weights and ok.incidences[0].test("sample_weight").statistic < 1e-14
    bad = audit_brdf(WeightedCosine(error=3 * WEIGHT_RTOL), angles_deg=(0.0,), samples=20_000)
    t = bad.incidences[0].test("sample_weight")
    assert not t.passed and t.statistic == pytest.approx(3 * WEIGHT_RTOL / (1 + 3 * WEIGHT_RTOL), rel=1e-6)
    assert "against f cos / pdf" in t.detail and "theta_o" in t.detail


# ---------------------------------------------------------------------------------------------
# Reproducibility
# ---------------------------------------------------------------------------------------------
def test_a_seed_reproduces_the_audit_and_another_seed_does_not():
    def figures(seed):
        a = audit_brdf(brdf("PhongLobe"), angles_deg=(30.0,), samples=50_000, seed=seed)
        i = a.incidences[0]
        return i.chi2.statistic, i.failed, i.mean_weight

    assert figures(11) == figures(11)
    assert figures(11) != figures(12)


# ---------------------------------------------------------------------------------------------
# Bad input: one line each
# ---------------------------------------------------------------------------------------------
def test_builtin_brdfs_have_nothing_to_sample():
    with pytest.raises(LightlabError, match="built-in BRDFs have no sample/pdf") as e:
        sampled_brdf(make_brdf("beckmann", alpha=0.3))
    assert "\n" not in str(e.value)


def test_a_user_brdf_without_pdf_is_refused():
    with pytest.raises(LightlabError, match="NoPdf: no pdf method"):
        audit_brdf(brdf("NoPdf"))
    with pytest.raises(LightlabError, match="no sample and no pdf method"):
        audit_brdf(load_brdf(f"{SAMPLING.parent / 'brdf_lobes.py'}:NonReciprocal"))


@pytest.mark.parametrize("angles", [(), (90.0,), (-1.0,), (float("nan"),)])
def test_bad_angles(angles):
    with pytest.raises(LightlabError, match="angle"):
        audit_brdf(brdf("PhongLobe"), angles_deg=angles, samples=10)


def _user(pdf_body: str):
    class Broken:
        def eval(self, wi, wo):
            return np.full(len(wi), 0.5 / math.pi)

        def sample(self, u1, u2, wi):
            r, phi = np.sqrt(u1), 2 * math.pi * u2
            return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], axis=-1)

    ns: dict = {"np": np, "math": math}
    exec(f"def pdf(self, wi, wo):\n    {pdf_body}\n", ns)
    Broken.pdf = ns["pdf"]
    return wrap_brdf(Broken(), name="broken.py:Broken")


@pytest.mark.parametrize("body,message", [
    ("raise ValueError('no pdf today')", "broken.py:Broken: pdf raised ValueError: no pdf today"),
    ("return np.full(len(wi), np.nan)", "broken.py:Broken: pdf returned nan at theta_i 0 deg, theta_o"),
    ("return np.zeros((len(wi), 2))", "broken.py:Broken: pdf returned shape"),
    ("return 'x'", "broken.py:Broken: pdf returned"),
])
def test_a_broken_pdf_is_one_line(body, message):
    with pytest.raises(LightlabError) as e:
        audit_brdf(_user(body), angles_deg=(0.0,), samples=1000)
    assert str(e.value).startswith(message) and "\n" not in str(e.value)
