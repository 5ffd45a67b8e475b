"""White furnace: Mitsuba's path tracer reads a BRDF's directional albedo on a sphere in a
constant environment of radiance 1; lightlab's quadrature must agree within the noise."""

from __future__ import annotations

import math

import pytest

from lightlab.physics.brdfs import make_brdf
from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

if not usable_variants(probe_mitsuba(), probe_llvm()):
    pytest.skip("no usable Mitsuba variant on this machine (see 'lightlab doctor')", allow_module_level=True)

from lightlab.checks import furnace  # noqa: E402

SPP = 16384
ANGLES = (0.0, 60.0)


@pytest.mark.parametrize("name, params", [("lambert", {"kd": 1.0}), ("modified-phong", {"exponent": 8.0}),
                                          ("beckmann", {"alpha": 0.5})])
def test_furnace_agrees_with_quadrature(name, params):
    rows = furnace.white_furnace(make_brdf(name, **params), ANGLES, spp=SPP)
    assert all(r.passed for r in rows), [r.to_dict() for r in rows]
    if name == "lambert":  # lossless: the furnace reads 1 (Heitz 2014)
        assert all(abs(r.mitsuba - 1.0) <= 4 * r.standard_error for r in rows)


def test_seed_normalisation_gains_energy_in_mitsuba_too():
    """(m+8)/(8 pi) at m = 8: albedo (m+8)(2^(-m/2)+m)/((m+2)(m+4)) = 1.075 at normal incidence;
    Mitsuba's furnace must read above 1 by many standard errors."""
    (row,) = furnace.white_furnace(make_brdf("normalized-blinn-phong", exponent=8.0), (0.0,), spp=SPP)
    m = 8.0
    assert row.passed and abs(row.lightlab - (m + 8) * (2 ** (-m / 2) + m) / ((m + 2) * (m + 4))) < 1e-9
    assert (row.mitsuba - 1.0) / row.standard_error > 5


def test_planted_wrong_normalisation_is_caught(monkeypatch):
    """Compare Mitsuba's furnace of the seed's normalisation with lightlab's albedo of the exact
    one: 7.5 % apart at normal incidence, which the z-test must reject."""
    exact = make_brdf("blinn-phong-exact", exponent=8.0)
    real = furnace.directional_albedo
    monkeypatch.setattr(furnace, "directional_albedo", lambda brdf, t: real(exact, t))
    (row,) = furnace.white_furnace(make_brdf("normalized-blinn-phong", exponent=8.0), (0.0,), spp=SPP)
    assert not row.passed and abs(row.z) > 5 and math.isclose(row.lightlab, 1.0, abs_tol=1e-9)
