"""The sampling audit on Mitsuba's own BSDFs, through MitsubaBSDF's numpy ``sample``/``pdf``:
correct BSDFs pass every test (returned weights included), and the known disagreement of Beckmann
visible-normal sampling at grazing incidence is found."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

_MITSUBA = probe_mitsuba()
_LLVM = probe_llvm() if _MITSUBA.version else None
USABLE = usable_variants(_MITSUBA, _LLVM) if _LLVM is not None else []
JIT_VARIANT = next((v for v in USABLE if v.startswith("llvm_") and v.endswith("_rgb")), None)
if JIT_VARIANT is None:
    pytest.skip(f"the audit's vectorised BSDF queries need an llvm_*_rgb variant; usable here: {USABLE}",
                allow_module_level=True)

pytestmark = pytest.mark.mitsuba

from lightlab.checks.audit import AUDIT_CASES, audit_brdf, audit_mitsuba, verdict_line  # noqa: E402
from lightlab.mitsuba_bridge.bsdfs import MitsubaBSDF  # noqa: E402
from lightlab.mitsuba_bridge.runtime import mitsuba  # noqa: E402


@pytest.fixture(scope="module")
def mi():
    return mitsuba(JIT_VARIANT)


CASES = dict(AUDIT_CASES)


def test_sample_and_pdf_wrappers_agree_with_mitsubas_weight(mi):
    """sample() returns Mitsuba's wo and weight; the weight is eval cos / pdf (float32)."""
    b = MitsubaBSDF("ggx", CASES["roughconductor ggx alpha=0.3"])
    n = 10_000
    rng = np.random.default_rng(0)
    wi = np.tile([math.sin(0.5), 0.0, math.cos(0.5)], (n, 1))
    wo, w = b.sample(rng.random(n), rng.random(n), wi)
    ok = w[:, 1] > 0
    assert wo.shape == (n, 3) and w.shape == (n, 3) and 0.8 < ok.mean() < 1.0
    assert np.allclose(np.linalg.norm(wo[ok], axis=1), 1.0, atol=1e-6)
    ratio = b.eval(wi[ok], wo[ok])[:, 1] * wo[ok, 2] / b.pdf(wi[ok], wo[ok])
    assert np.allclose(w[ok, 1], ratio, rtol=1e-5)


@pytest.mark.parametrize("name", ["diffuse", "roughconductor ggx alpha=0.3 visible", "roughconductor beckmann alpha=0.3"])
def test_correct_bsdfs_pass(mi, name):
    a = audit_brdf(MitsubaBSDF(name, CASES[name]), samples=300_000)
    assert a.passed, verdict_line([a], "audit-mitsuba")
    assert a.returns_weights and all(i.test("sample_weight").passed for i in a.incidences)


def test_beckmann_visible_normals_disagree_at_grazing_incidence(mi):
    """Mitsuba 3.9.1's Beckmann visible-normal sampling draws exact visible normals, while its
    pdf and eval use Walter's rational Smith G1: the pdf does not integrate to the fraction of
    valid samples (measured at 1e6 samples: 0.987 against 0.984, p ~ 1e-110), so the mean weight
    misses the albedo (z ~ -12), while each weight equals eval cos / pdf and the shape passes."""
    name = "roughconductor beckmann alpha=1 visible"
    [a] = audit_mitsuba([(name, CASES[name])], angles_deg=(80.0,))
    i = a.incidences[0]
    assert {t.test for t in i.tests if not t.passed} == {"pdf_integral", "mean_weight"}
    assert i.test("chi2").passed and i.test("sample_weight").passed
    assert i.pdf_integral - (1 - i.failed_fraction) > 0.002
    line = verdict_line([a], "audit-mitsuba")
    assert line.startswith("audit-mitsuba: FAIL: 2 of 5 tests: pdf integral failed 1 of 1 (worst: theta_i 80 deg: ")
