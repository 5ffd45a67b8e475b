"""
Auditing Mitsuba's BSDFs
========================

Sampling consistency of Mitsuba's own BSDFs, measured by lightlab: the mean of a BSDF's sample
weights ``f cos / pdf`` (what Mitsuba's path tracer uses) must equal the integral of its ``eval``
(what its next-event estimation uses). lightlab integrates Mitsuba's ``eval`` with its deterministic
quadrature (:func:`lightlab.checks.energy.engine.directional_albedo`) and compares it with the mean weight of
``bsdf.sample`` over :data:`SAMPLES` draws, reporting the z-score (mean - quadrature) / (sd / sqrt N).
|z| > :data:`Z_LIMIT` (Sidak-corrected 1 % over the table) says plainly that sampling and eval
disagree beyond noise. (pbrt-v4 tests energy the same way with 16384 samples and a 1.01 bound;
here the bound is the noise itself.)

- :data:`AUDIT_CASES`, :class:`AuditRow`, :func:`audit` (Mitsuba's BSDFs through
  :class:`lightlab.mitsuba_bridge.bsdfs.MitsubaBSDF`).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from lightlab.checks.compare import sidak_alpha, z_critical
from lightlab.checks.energy.engine import directional_albedo
from lightlab.mitsuba_bridge.bsdfs import MitsubaBSDF
from lightlab.physics.brdfs.user import wrap_brdf

__all__ = ["AUDIT_CASES", "AuditRow", "audit", "SAMPLES", "Z_LIMIT"]

SAMPLES = 1_000_000
"""Sample-weight draws per case."""

AUDIT_CASES: list[tuple[str, dict]] = (
    [("diffuse", {"type": "diffuse", "reflectance": 1.0})]
    + [(f"roughconductor {dist} alpha={a:g}{' visible' if vis else ''}",
        {"type": "roughconductor", "material": "none", "distribution": dist, "alpha": a, "sample_visible": vis})
       for dist in ("beckmann", "ggx") for a in (0.05, 0.3, 1.0) for vis in (True, False)]
)
"""Mitsuba BSDFs audited by default (Fresnel = 1 conductors, so their albedo is their masking loss)."""

INCIDENCES_DEG = (0.0, 45.0, 80.0)


def _z_limit(n_tests: int, significance: float = 0.01) -> float:
    return z_critical(sidak_alpha(significance, n_tests))


Z_LIMIT = _z_limit(len(AUDIT_CASES) * len(INCIDENCES_DEG))
"""|z| beyond which a case fails (1 % family-wise over the default table)."""


@dataclass(frozen=True)
class AuditRow:
    """One BSDF at one incidence."""

    bsdf: str
    theta_deg: float
    quadrature: float
    quadrature_error: float
    sample_mean: float
    sample_sd: float
    samples: int
    z: float
    consistent: bool
    seconds: float

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return asdict(self)


def audit(cases: list[tuple[str, dict]] | None = None, samples: int = SAMPLES,
          incidences_deg: tuple[float, ...] = INCIDENCES_DEG) -> list[AuditRow]:
    """Quadrature of eval against the mean sample weight for each case and incidence."""
    cases = cases or AUDIT_CASES
    z_limit = _z_limit(len(cases) * len(incidences_deg))
    rows = []
    for name, spec in cases:
        b = MitsubaBSDF(name, spec)
        # Dr.Jit compiles a kernel on the first call: the user-BRDF timing probe would extrapolate
        # that one-off cost, so it is skipped (eval is vectorised)
        analysable = wrap_brdf(b, time_limit_s=None)
        for deg in incidences_deg:
            t0 = time.perf_counter()
            theta = math.radians(deg)
            albedo, err = directional_albedo(analysable, theta)
            q = float(np.max(albedo)) if np.ndim(albedo) else float(albedo)
            e = float(np.max(err)) if np.ndim(err) else float(err)
            w = b.sample_weights(theta, samples)
            mean, sd = float(w.mean()), float(w.std(ddof=1))
            se = sd / math.sqrt(samples)
            # float32 eval: the quadrature of a float32 function carries ~1e-6 relative error
            scale = math.sqrt(se * se + e * e + (2e-6 * q) ** 2)
            z = (mean - q) / scale if scale > 0 else 0.0
            rows.append(AuditRow(name, deg, q, e, mean, sd, samples, z, abs(z) <= z_limit, time.perf_counter() - t0))
    return rows
