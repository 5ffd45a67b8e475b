"""
Sampling audit of a BRDF
========================

Whether a BRDF's importance sampler, its pdf and its eval tell one consistent story: what a path
tracer does with them (it draws wo with ``sample``, weights it by f cos(theta_o) / pdf, and uses
``pdf`` again for multiple importance sampling) must reproduce what next-event estimation computes
from ``eval`` alone. At each incidence theta_i (wi = (sin theta_i, 0, cos theta_i), the audit draws
N samples from ``sample`` with uniforms from numpy's PCG64 (a fixed seed; PCG64's stream is the
same on every machine, so the verdict is reproducible; no float is ever hashed) and runs these
tests (:data:`TESTS`):

``chi2`` (chi-square of sample against pdf, Mitsuba 3's test)
    The valid samples are binned on an equal-area grid over the hemisphere
    (:class:`lightlab.checks.sampling.HemisphereGrid`, 50 x 100 cells by default); the expected
    count of each cell is the pdf integrated over the cell (an adaptive Gauss-Legendre cubature per
    cell), scaled to the number of valid samples. Pearson's statistic with cells of expected count
    below 5 pooled (:func:`lightlab.checks.sampling.chi_square`); samples in a cell where the pdf
    integrates to 0 reject outright. The normalisation is left to the next test, so this one
    judges the shape of the sampled distribution. Reported: the cell with the largest
    contribution (its centre, in degrees).
``pdf_integral`` (the integral of the pdf over the hemisphere)
    With I the cell cubature's total (error estimate E) and K the number of failed samples
    (returned on or below the horizon; for a sampler that returns weights, also a weight of 0):
    under a correct pdf K is binomial(N, 1 - I), with I known to within delta = E + rho I (rho:
    the sampler's rounding, :data:`ROUNDING`). The test is the exact two-sided binomial test
    against the least favourable probability in [1 - I - delta, 1 - I + delta]
    (:func:`lightlab.checks.sampling.binomial_p_value`; exact also for the one failure in 1e6 that
    a lobe grazing the horizon gives), and I > 1 + delta fails outright. So I = 1 within the
    quadrature's error when no sample fails, I < 1 by the failure rate when some do; a pdf
    scaled by 0.9 is 300 standard deviations off at N = 1e6.
``pdf_support`` (deterministic)
    The pdf is >= 0 at every quadrature node, and > 0 at every valid sampled direction where
    f > 0 (a sample the pdf calls impossible: its weight would be infinite).
``mean_weight`` (the existing audit's z-test)
    The mean of the weights f cos(theta_o) / pdf (0 for failed samples) estimates the directional
    albedo; lightlab's deterministic quadrature of ``eval``
    (:func:`lightlab.checks.energy.engine.directional_albedo`) gives it exactly. z = (mean - albedo)
    / sqrt(sd^2 / N + E_albedo^2 + (rho albedo)^2), per channel (an RGB BRDF's channels
    Sidak-corrected together). For a sampler that returns weights (Mitsuba's), its own weights are
    averaged (what its path tracer uses); for the user protocol (``sample`` returns wo only) the
    audit computes them from ``eval`` and ``pdf``.
``sample_weight`` (deterministic; samplers that return weights only)
    Each returned weight against f cos(theta_o) / pdf at the same (wi, wo): relative difference at
    most :data:`WEIGHT_RTOL`.

The statistical tests (``chi2``, ``pdf_integral``, ``mean_weight``: :data:`STATISTICAL_TESTS`) of
one run form one family at significance :data:`SIGNIFICANCE` = 0.01: each runs at the Sidak level
``1 - 0.99^(1/n)`` over the n of them (3 per incidence per BRDF), as Mitsuba's ``ChiSquareTest.run``
corrects over ``test_count``. A correct sampler therefore fails a run with probability at most 1 %
(Sidak is exact for independent tests; the tests of one incidence share samples, which makes it
conservative); k runs with different seeds all pass with probability at least 0.99^k.

What it cannot see: a lobe narrower than a cell (cells span about 1/rows in cos theta, 1.1 to
2.3 degrees in theta away from the pole at 50 rows; the top band is a cap of 11.5 degrees, cut
into 100 sectors) puts its samples in a few cells, so the chi-square test has few degrees of
freedom and little power there (``dof`` in the JSON; with one cell left it cannot run, and rejects
saying so: raise ``--resolution``); the pdf integral and the mean weight still judge it. Delta
(perfectly specular) lobes have no pdf to integrate.

- :data:`TESTS`, :class:`TestResult`, :class:`IncidenceAudit`, :class:`BRDFAudit`,
  :func:`audit_brdf` (any BRDF with ``sample`` and ``pdf``: a user BRDF, Mitsuba's through
  :class:`lightlab.mitsuba_bridge.bsdfs.MitsubaBSDF`), :func:`sampled_brdf` (the adapter),
  :func:`verdict_line`; :data:`AUDIT_CASES` and :func:`audit_mitsuba` (Mitsuba's own BSDFs).

References: Mitsuba 3, ``src/python/python/chi2.py`` (ChiSquareTest, SphericalDomain,
BSDFAdapter); pbrt-v4, ``src/pbrt/bsdfs_test.cpp`` (chi-square tests of every BxDF's sampling at
significance 0.01 with 1e6 samples, and energy as the mean of f |cos| / pdf); Z. Sidak, JASA 62
(1967).
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lightlab.checks.compare import sidak_alpha, z_critical
from lightlab.checks.energy.engine import directional_albedo
from lightlab.checks.sampling import ChiSquare, HemisphereGrid, binomial_p_value, chi_square
from lightlab.errors import LightlabError
from lightlab.mitsuba_bridge.bsdfs import MitsubaBSDF
from lightlab.numbers import significant
from lightlab.physics.arrays import NUMPY, vec3
from lightlab.physics.brdfs.base import BRDF
from lightlab.physics.brdfs.user import CALL_BATCH, UserBRDF, takes_xp, wrap_brdf

__all__ = [
    "AUDIT_CASES",
    "INCIDENCES_DEG",
    "ROUNDING",
    "SAMPLES",
    "SIGNIFICANCE",
    "STATISTICAL_TESTS",
    "TESTS",
    "WEIGHT_RTOL",
    "BRDFAudit",
    "IncidenceAudit",
    "Sampled",
    "TestResult",
    "audit_brdf",
    "audit_mitsuba",
    "format_number",
    "sampled_brdf",
    "verdict_line",
]

SAMPLES = 1_000_000
"""Samples per incidence (pbrt-v4's and Mitsuba's chi-square tests use 1e6 too)."""

INCIDENCES_DEG = (0.0, 30.0, 60.0, 80.0)
"""Default incidence angles theta_i (degrees)."""

SIGNIFICANCE = 0.01
"""Family-wise significance of one run (all its statistical tests together)."""

TESTS: dict[str, str] = {
    "chi2": "chi-square",
    "pdf_integral": "pdf integral",
    "pdf_support": "pdf support",
    "mean_weight": "mean weight",
    "sample_weight": "sample weights",
}
"""The tests, by key, with the label the table and the verdict line use (module docstring)."""

STATISTICAL_TESTS = ("chi2", "pdf_integral", "mean_weight")
"""The tests of the Sidak family (the others are deterministic)."""

WEIGHT_RTOL = 1e-4
"""Largest relative difference of a returned weight from f cos / pdf at the same pair. Measured on
Mitsuba 3.9.1's diffuse and roughconductor (Beckmann, GGX; alpha 0.05, 0.3, 1; with and without
visible normals; 0 to 80 degrees), float32 throughout: at most 2.2e-6 over 1e6 samples each."""

ROUNDING = {"float64": 1e-12, "float32": 1e-6}
"""Relative rounding of a sampler's arithmetic, a floor of the z-tests' scales: numpy float64 (user
BRDFs) and float32 (Mitsuba; its pdf integral over the grid differed from 1 by up to 4e-8 on the
diffuse BSDF, its quadrature of eval by ~1e-6)."""

CHUNK = 1 << 20
"""Samples drawn and evaluated per batch (bounded memory at any N)."""

AUDIT_CASES: list[tuple[str, dict]] = (
    [("diffuse", {"type": "diffuse", "reflectance": 1.0})]
    + [(f"roughconductor {dist} alpha={a:g}{' visible' if vis else ''}",
        {"type": "roughconductor", "material": "none", "distribution": dist, "alpha": a, "sample_visible": vis})
       for dist in ("beckmann", "ggx") for a in (0.05, 0.3, 1.0) for vis in (True, False)]
)
"""Mitsuba BSDFs audited by default (Fresnel = 1 conductors, so their albedo is their masking loss)."""


# ---------------------------------------------------------------------------------------------
# The adapter: any BRDF with sample and pdf, as the audit calls it
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sampled:
    """A BRDF as the audit calls it (Mitsuba's chi2.py has adapters of the same role).

    Attributes
    ----------
    name, params
        For the report.
    eval
        (N, 3) wi, (N, 3) wo -> (N, C) f in 1/sr (C = 1 grey, 3 RGB), 0 unless both are above the
        horizon.
    sample
        (N,) u1, (N,) u2, (N, 3) wi -> (wo (N, 3), weight (N, C) or None): the sampler's weights
        f cos / pdf when it returns them (Mitsuba's), else None.
    pdf
        (N, 3) wi, (N, 3) wo -> (N,) solid-angle pdf in 1/sr (asked only above the horizon).
    analysable
        What :func:`lightlab.checks.energy.engine.directional_albedo` integrates.
    precision
        ``"float64"`` or ``"float32"``: the sampler's arithmetic (:data:`ROUNDING`).
    """

    name: str
    params: dict[str, Any]
    eval: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sample: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray | None]]
    pdf: Callable[[np.ndarray, np.ndarray], np.ndarray]
    analysable: Any
    precision: str = "float64"


def format_number(x: float) -> str:
    """A figure by lightlab's one rule (:func:`lightlab.numbers.significant`, the report's too);
    a non-finite one as Python writes it.

    Examples
    --------
    >>> [format_number(v) for v in (0.0, 3.0, 0.91743, 4938.05, 2.5e-12, 91402860.15, -0.0298, float("inf"))]
    ['0', '3', '0.917', '4940', '2.50e-12', '9.14e7', '-0.0298', 'inf']
    """
    v = float(x)
    return significant(v) if math.isfinite(v) else str(v)


def _one_line(text: Any) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= 200 else line[:197] + "..."


def _deg(v: np.ndarray) -> tuple[float, float]:
    """(theta, phi) of a direction in degrees (phi in [0, 360))."""
    x, y, z = (float(c) for c in np.asarray(v, dtype=float)[:3])
    return math.degrees(math.atan2(math.hypot(x, y), z)), math.degrees(math.atan2(y, x)) % 360.0


def _direction_text(theta_phi: tuple[float, float]) -> str:
    return f"theta_o {format_number(theta_phi[0])} deg, phi_o {format_number(theta_phi[1])} deg"


def _user_pdf(b: UserBRDF) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The user's ``pdf`` on (N, 3) pairs, checked: one line naming the spec when it raises, returns
    the wrong shape or a non-finite value (negative values pass: ``pdf_support`` judges them)."""
    fn = b.impl.pdf
    portable = takes_xp(fn)  # the portable protocol: Vec3 directions and the namespace xp

    def where(exc: BaseException) -> str:
        frames = traceback.extract_tb(exc.__traceback__)
        mine = [f for f in frames if f.filename in b.files]
        f = (mine or frames or [None])[-1]
        return f" ({Path(f.filename).name}:{f.lineno})" if f is not None else ""

    def pdf(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        n = wi.shape[0]
        out = np.empty(n)
        for a in range(0, n, CALL_BATCH):
            s = slice(a, a + CALL_BATCH)
            wi_s, wo_s = np.ascontiguousarray(wi[s]), np.ascontiguousarray(wo[s])
            m = wi_s.shape[0]
            try:
                r = fn(vec3(wi_s), vec3(wo_s), xp=NUMPY) if portable else fn(wi_s, wo_s)
            except Exception as exc:  # noqa: BLE001 - a user's code: any failure is their error
                raise LightlabError(f"{b.name}: pdf raised {type(exc).__name__}: {_one_line(exc)}{where(exc)}") from None
            try:
                arr = np.asarray(r, dtype=float)
            except (TypeError, ValueError):
                raise LightlabError(f"{b.name}: pdf returned {type(r).__name__}, not an array of numbers") from None
            if portable and arr.ndim == 0:
                arr = np.broadcast_to(arr, (m,))
            if arr.shape != (m,):
                raise LightlabError(f"{b.name}: pdf returned shape {arr.shape} for {m} direction pairs; expected ({m},)")
            bad = ~np.isfinite(arr)
            if bad.any():
                k = int(np.argmax(bad))
                ti, _ = _deg(wi_s[k])
                raise LightlabError(f"{b.name}: pdf returned {arr[k]} at theta_i {format_number(ti)} deg, "
                                    f"{_direction_text(_deg(wo_s[k]))}")
            out[s] = arr
        return out

    return pdf


def sampled_brdf(brdf: Any) -> Sampled:
    """The audit's view of a BRDF that can be sampled.

    Parameters
    ----------
    brdf
        A :class:`lightlab.physics.brdfs.user.UserBRDF` with ``sample`` and ``pdf`` (the user
        protocol: ``sample`` returns wo only), a :class:`lightlab.mitsuba_bridge.bsdfs.MitsubaBSDF`
        (``sample`` returns wo and Mitsuba's weights), or any object with ``eval``, ``sample`` and
        ``pdf`` on (N, 3) arrays.

    Raises
    ------
    LightlabError
        One line: the BRDF has no ``sample`` or no ``pdf`` (lightlab's built-ins have neither:
        their energy is integrated, never sampled).
    """
    if isinstance(brdf, UserBRDF):
        missing = [m for m in ("sample", "pdf") if not callable(getattr(brdf.impl, m, None))]
        if missing:
            raise LightlabError(f"{brdf.name}: no {' and no '.join(missing)} method, so there is no sampling to audit "
                                "(the audit needs sample(u1, u2, wi) and pdf(wi, wo); see lightlab audit --help)")

        def user_sample(u1: np.ndarray, u2: np.ndarray, wi: np.ndarray) -> tuple[np.ndarray, None]:
            return brdf.sample(u1, u2, wi), None

        return Sampled(brdf.name, dict(brdf.params), brdf.eval_channels, user_sample, _user_pdf(brdf), brdf)
    if isinstance(brdf, MitsubaBSDF):
        # Dr.Jit compiles a kernel on the first call: the user-BRDF timing probe would extrapolate
        # that one-off cost, so it is skipped (eval is vectorised)
        return Sampled(brdf.name, {}, brdf.eval, brdf.sample, brdf.pdf, wrap_brdf(brdf, time_limit_s=None), "float32")
    name = getattr(brdf, "name", type(brdf).__name__)
    if not (callable(getattr(brdf, "sample", None)) and callable(getattr(brdf, "pdf", None))):
        if isinstance(brdf, BRDF):
            raise LightlabError(f"{name}: lightlab's built-in BRDFs have no sample/pdf (their energy is integrated by "
                                "quadrature, never sampled), so there is nothing to audit; audit a user BRDF "
                                "(path/to/file.py:ClassName) or Mitsuba's BSDFs (lightlab audit-mitsuba)")
        raise LightlabError(f"{name}: no sample(u1, u2, wi) and pdf(wi, wo), so there is no sampling to audit")

    def generic_sample(u1: np.ndarray, u2: np.ndarray, wi: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        out = brdf.sample(u1, u2, wi)
        return (np.asarray(out[0], float), np.asarray(out[1], float)) if isinstance(out, tuple) else (np.asarray(out, float), None)

    def generic_eval(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        f = np.asarray(brdf.eval(wi, wo), dtype=float)
        return f.reshape(wi.shape[0], -1)

    def generic_pdf(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        return np.asarray(brdf.pdf(wi, wo), dtype=float).reshape(wi.shape[0])

    return Sampled(str(name), {}, generic_eval, generic_sample, generic_pdf, brdf)


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TestResult:
    """One test at one incidence.

    Attributes
    ----------
    test
        Its key in :data:`TESTS`.
    passed
        The verdict.
    statistic, limit
        chi2, pdf_integral: the p-value and the per-test level alpha (passes when p >= alpha);
        mean_weight: |z| and its critical value; pdf_support: the number of violations and 0;
        sample_weight: the largest relative difference and :data:`WEIGHT_RTOL`.
    severity
        How far it is from passing, comparable within one test (the chi-square's normal deviate
        (X - dof) / sqrt(2 dof), the normal approximation of the integral's deviation, |z|, a
        count, a relative difference): the worst is reported.
    detail
        One line: the figures and the worst cell or direction (degrees).
    worst_deg
        (theta_o, phi_o) of that cell's centre or direction in degrees, or None.
    """

    __test__ = False  # not a pytest test class

    test: str
    passed: bool  # a Python bool (``is False`` works): see __post_init__
    statistic: float
    limit: float
    severity: float
    detail: str
    worst_deg: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "passed", bool(self.passed))  # never a numpy bool
        object.__setattr__(self, "statistic", float(self.statistic))


@dataclass(frozen=True)
class IncidenceAudit:
    """The audit of one BRDF at one incidence: the measured figures and the tests' verdicts.

    Attributes
    ----------
    theta_deg
        Incidence theta_i (degrees).
    samples, failed
        N, and the samples returned on or below the horizon (or with weight 0).
    chi2
        The chi-square test (:class:`lightlab.checks.sampling.ChiSquare`).
    pdf_integral, pdf_integral_error
        The pdf's integral over the hemisphere by the cell cubature, and its error estimate.
    mean_weight, weight_sd, albedo, albedo_error
        Per channel (1 or 3): the mean and standard deviation of the weights, lightlab's
        quadrature of the directional albedo and its error estimate (dimensionless).
    tests
        The verdicts, in :data:`TESTS` order.
    seconds
        Wall time of this incidence (s).
    """

    theta_deg: float
    samples: int
    failed: int
    chi2: ChiSquare
    pdf_integral: float
    pdf_integral_error: float
    mean_weight: tuple[float, ...]
    weight_sd: tuple[float, ...]
    albedo: tuple[float, ...]
    albedo_error: tuple[float, ...]
    tests: tuple[TestResult, ...]
    seconds: float

    @property
    def passed(self) -> bool:
        return all(t.passed for t in self.tests)

    @property
    def failed_fraction(self) -> float:
        return self.failed / self.samples

    def test(self, key: str) -> TestResult | None:
        """The verdict of one test, or None when it did not run here."""
        return next((t for t in self.tests if t.test == key), None)


@dataclass(frozen=True)
class BRDFAudit:
    """The sampling audit of one BRDF (:func:`audit_brdf`).

    Attributes
    ----------
    brdf, params
        Its name and parameters.
    incidences
        One :class:`IncidenceAudit` per incidence.
    samples, seed
        N per incidence and the PCG64 seed.
    grid
        The chi-square grid (rows in cos theta, columns in phi).
    alpha, z_limit, family
        The per-test level of the statistical tests, the |z| critical value at it, and the size of
        the Sidak family (tests in the run).
    seconds
        Wall time of the audit (s).
    returns_weights
        Whether the sampler returned its own weights (then ``sample_weight`` ran).
    """

    brdf: str
    params: dict[str, Any]
    incidences: tuple[IncidenceAudit, ...]
    samples: int
    seed: int
    grid: HemisphereGrid
    alpha: float
    z_limit: float
    family: int
    seconds: float = 0.0
    returns_weights: bool = False

    @property
    def passed(self) -> bool:
        return all(i.passed for i in self.incidences)

    @property
    def tests_run(self) -> int:
        return sum(len(i.tests) for i in self.incidences)

    def failures(self) -> list[tuple[IncidenceAudit, TestResult]]:
        """(incidence, failed test) pairs."""
        return [(i, t) for i in self.incidences for t in i.tests if not t.passed]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {
            "brdf": self.brdf,
            "params": self.params,
            "samples": self.samples,
            "seed": self.seed,
            "grid": {"rows": self.grid.rows, "columns": self.grid.columns},
            "significance": SIGNIFICANCE,
            "family": self.family,
            "alpha": self.alpha,
            "z_limit": self.z_limit,
            "returns_weights": self.returns_weights,
            "passed": self.passed,
            "seconds": self.seconds,
            "incidences": [
                {
                    "theta_deg": i.theta_deg,
                    "samples": i.samples,
                    "failed": i.failed,
                    "failed_fraction": i.failed_fraction,
                    "chi2": asdict(i.chi2),
                    "pdf_integral": i.pdf_integral,
                    "pdf_integral_error": i.pdf_integral_error,
                    "mean_weight": list(i.mean_weight),
                    "weight_sd": list(i.weight_sd),
                    "albedo": list(i.albedo),
                    "albedo_error": list(i.albedo_error),
                    "passed": i.passed,
                    "tests": [
                        {**asdict(t), "label": TESTS[t.test],
                         "worst_deg": list(t.worst_deg) if t.worst_deg is not None else None}
                        for t in i.tests
                    ],
                    "seconds": i.seconds,
                }
                for i in self.incidences
            ],
        }


# ---------------------------------------------------------------------------------------------
# The audit
# ---------------------------------------------------------------------------------------------
def _finite(x: float) -> float:
    """A JSON-safe float (inf -> the largest float)."""
    return float(np.clip(x, -np.finfo(float).max, np.finfo(float).max)) if not math.isnan(x) else x


def _grey(a: np.ndarray) -> np.ndarray:
    """(N, 3) values whose channels are all equal as one column (N, 1) (cheaper to compare)."""
    if a.shape[1] == 3 and np.array_equal(a[:, 0], a[:, 1]) and np.array_equal(a[:, 1], a[:, 2]):
        return a[:, 1:2]
    return a


def _audit_incidence(s: Sampled, theta_deg: float, samples: int, rng: np.random.Generator, grid: HemisphereGrid,
                     alpha: float, z_limit: float, albedo: np.ndarray, albedo_err: np.ndarray) -> IncidenceAudit:
    t0 = time.perf_counter()
    theta = math.radians(theta_deg)
    wi1 = np.array([math.sin(theta), 0.0, math.cos(theta)])
    rounding = ROUNDING[s.precision]

    # expected: the pdf integrated over every cell
    cells = grid.integrate(lambda d: s.pdf(np.broadcast_to(wi1, d.shape), d))

    # observed: N samples, binned; weights and support on the sampled directions
    hist = np.zeros(grid.cells)
    failed = 0
    channels = albedo.shape[-1]
    w_sum = np.zeros(channels)
    w_sq = np.zeros(channels)
    support_bad, support_first = 0, None
    returns_weights = False
    weight_rel, weight_at, weight_pair = 0.0, None, (0.0, 0.0)
    done = 0
    while done < samples:
        m = min(CHUNK, samples - done)
        u = rng.random((m, 2))
        wi = np.ascontiguousarray(np.broadcast_to(wi1, (m, 3)))
        wo, weight = s.sample(u[:, 0], u[:, 1], wi)
        wo = np.asarray(wo, dtype=float)
        length = np.sqrt(np.einsum("ij,ij->i", wo, wo))
        cell = grid.cell_of(wo)
        if weight is not None:
            returns_weights = True
            weight = _grey(np.asarray(weight, dtype=float).reshape(m, -1))
            cell = np.where(np.any(weight != 0, axis=1), cell, -1)
        valid = cell >= 0
        n_valid = int(valid.sum())
        failed += m - n_valid
        hist += grid.histogram(cell)
        if n_valid == m:  # the common case: no copies
            wv, wiv = wo / length[:, None], wi
        else:
            idx = np.flatnonzero(valid)
            wv, wiv = wo[idx] / length[idx, None], wi[idx]
        f = _grey(np.asarray(s.eval(wiv, wv), dtype=float).reshape(n_valid, -1))
        p = s.pdf(wiv, wv)
        positive = p > 0
        bad = ~positive & ((p < 0) | np.any(f > 0, axis=1))
        if bad.any():
            if support_first is None:
                support_first = _deg(wv[int(np.argmax(bad))])
            support_bad += int(bad.sum())
        # the weight f cos(theta_o) / pdf (0 where the pdf is not positive: pdf_support's business)
        computed = f * (wv[:, 2] / np.where(positive, p, np.inf))[:, None]
        if weight is not None:
            given = weight if n_valid == m else weight[idx]
            if given.shape[1] != computed.shape[1]:
                given, computed = np.broadcast_arrays(given, computed)
            diff = np.abs(given - computed)
            scale = np.maximum(np.abs(given), np.abs(computed))
            rel = np.max(diff / np.where(scale > 0, scale, 1.0), axis=1) * positive
            k = int(np.argmax(rel)) if rel.size else 0
            if rel.size and rel[k] > weight_rel:
                c = int(np.argmax(diff[k]))
                weight_rel, weight_at = float(rel[k]), _deg(wv[k])
                weight_pair = (float(given[k, c]), float(computed[k, c]))
            used = weight  # the sampler's own weights, all of them (what its path tracer adds up)
        else:
            used = computed  # failed samples add 0
        if used.shape[1] not in (1, channels):
            raise LightlabError(f"{s.name}: {used.shape[1]} weight channels, but its eval has {channels}")
        w_sum += used.sum(axis=0)  # a grey column broadcasts over the channels
        w_sq += np.einsum("ij,ij->j", used, used)
        done += m

    valid_n = samples - failed
    tests: list[TestResult] = []

    # chi-square: the shape of the sampled distribution against the pdf's
    integral = cells.total
    expected = cells.values * (valid_n / integral) if integral > 0 else np.zeros(grid.cells)
    chi = chi_square(hist, expected)
    if chi.worst_cell >= 0:
        worst = grid.cell_centre_deg(chi.worst_cell)
        where = (f"cell {_direction_text(worst)}: {format_number(chi.worst_observed)} observed, "
                 f"{format_number(chi.worst_expected)} expected")
    else:
        worst, where = None, "no cell"
    if integral <= 0:
        why = "the pdf integrates to 0"
    elif chi.zero_support:
        why = f"{chi.zero_support} samples in cells where the pdf integrates to 0"
    elif chi.dof < 1:
        why = (f"only {chi.dof + 1} cell(s) with 5 or more expected samples: the lobe is narrower than the grid "
               "(raise --resolution)")
    else:
        why = f"chi2/dof {format_number(chi.statistic / chi.dof)} ({chi.dof} dof), p {format_number(chi.p_value)}"
    deviate = (chi.statistic - chi.dof) / math.sqrt(2.0 * chi.dof) if chi.dof >= 1 else math.inf
    if chi.zero_support or integral <= 0:
        deviate = math.inf
    tests.append(TestResult("chi2", chi.p_value >= alpha and chi.dof >= 1 and not chi.zero_support, chi.p_value,
                            alpha, _finite(deviate), f"{why}, limit {format_number(alpha)}; worst {where}", worst))

    # the pdf's integral against the fraction of valid samples: the failures are binomial with
    # probability 1 - integral, known to within the quadrature's error and the rounding
    q = failed / samples
    delta = cells.total_error + rounding * abs(integral)
    if integral - delta > 1.0 or integral + delta < 0.0:
        p_int = 0.0
    else:
        p_int = binomial_p_value(failed, samples, max(0.0, 1.0 - integral - delta), min(1.0, 1.0 - integral + delta))
    i_clip = min(max(integral, 0.0), 1.0)
    deviate = abs(integral - (1.0 - q)) / math.sqrt(i_clip * (1.0 - i_clip) / samples + delta * delta + 1e-300)
    tests.append(TestResult("pdf_integral", p_int >= alpha, p_int, alpha, _finite(deviate),
                            f"integral {format_number(integral)} (+- {format_number(cells.total_error)}) against "
                            f"1 - failed fraction {format_number(1.0 - q)} ({failed:,} of {samples:,} samples failed; "
                            f"p {format_number(p_int)}, limit {format_number(alpha)})"))

    # support: pdf >= 0 on the grid, > 0 where sampled with f > 0
    if cells.min_value < 0:
        at = _deg(cells.min_direction)
        tests.append(TestResult("pdf_support", False, float(support_bad + 1), 0.0, float(support_bad + 1),
                                f"pdf {format_number(cells.min_value)} < 0 at {_direction_text(at)}", at))
    elif support_bad:
        tests.append(TestResult("pdf_support", False, float(support_bad), 0.0, float(support_bad),
                                f"pdf <= 0 at {support_bad} sampled directions where f > 0 (first at "
                                f"{_direction_text(support_first)})", support_first))
    else:
        tests.append(TestResult("pdf_support", True, 0.0, 0.0, 0.0, "pdf >= 0 on the grid, > 0 wherever sampled"))

    # the mean weight against lightlab's quadrature of the albedo (per channel)
    mean = w_sum / samples
    var = np.maximum(w_sq / samples - mean * mean, 0.0) * samples / max(samples - 1, 1)
    sd = np.sqrt(var)
    distinct = 1 if np.allclose(albedo, albedo[0], rtol=0, atol=0) and np.allclose(mean, mean[0], rtol=0, atol=0) else channels
    z_w_lim = z_limit if distinct == 1 else z_critical(sidak_alpha(alpha, distinct))
    scale_w = np.sqrt(var / samples + albedo_err**2 + (rounding * np.abs(albedo)) ** 2)
    z_w = np.where(scale_w > 0, (mean - albedo) / np.where(scale_w > 0, scale_w, 1.0), 0.0)
    c = int(np.argmax(np.abs(z_w)))
    channel = "" if distinct == 1 else f" (channel {'RGB'[c]})"
    tests.append(TestResult("mean_weight", bool(np.all(np.abs(z_w) <= z_w_lim)), _finite(float(abs(z_w[c]))), z_w_lim,
                            _finite(float(abs(z_w[c]))),
                            f"mean weight {format_number(mean[c])} against albedo {format_number(albedo[c])}{channel} "
                            f"(z {format_number(z_w[c])}, limit {format_number(z_w_lim)})"))

    if returns_weights:
        tests.append(TestResult("sample_weight", weight_rel <= WEIGHT_RTOL, weight_rel, WEIGHT_RTOL, weight_rel,
                                f"largest relative difference {format_number(weight_rel)} (limit {WEIGHT_RTOL:g})"
                                + (f": weight {format_number(weight_pair[0])} against f cos / pdf "
                                   f"{format_number(weight_pair[1])} at "
                                   f"{_direction_text(weight_at)}" if weight_at is not None else ""),
                                weight_at))

    return IncidenceAudit(theta_deg, samples, failed, chi, integral, cells.total_error, tuple(map(float, mean)),
                          tuple(map(float, sd)), tuple(map(float, albedo)), tuple(map(float, albedo_err)),
                          tuple(tests), time.perf_counter() - t0)


def _check_angles(angles_deg: Sequence[float]) -> tuple[float, ...]:
    angles = tuple(float(a) for a in angles_deg)
    if not angles:
        raise LightlabError("no incidence angles to audit")
    for a in angles:
        if not (math.isfinite(a) and 0.0 <= a < 90.0):
            raise LightlabError(f"incidence angle {a:g} deg: the sampling audit needs angles in [0, 90) degrees")
    return angles


def audit_brdf(brdf: Any, angles_deg: Sequence[float] = INCIDENCES_DEG, samples: int = SAMPLES, seed: int = 0,
               grid: HemisphereGrid | None = None, family: int | None = None, stream: int = 0) -> BRDFAudit:
    """The sampling audit of one BRDF at each incidence (module docstring: the tests).

    Parameters
    ----------
    brdf
        A user BRDF with ``sample`` and ``pdf``, a :class:`~lightlab.mitsuba_bridge.bsdfs.MitsubaBSDF`,
        or a :class:`Sampled` (see :func:`sampled_brdf`).
    angles_deg
        Incidences theta_i in [0, 90) degrees (wi in the x-z plane).
    samples
        N per incidence.
    seed
        The PCG64 seed; incidence k of stream s draws from ``SeedSequence(seed, spawn_key=(s, k))``.
    grid
        The chi-square grid (default :class:`~lightlab.checks.sampling.HemisphereGrid`, 50 x 100).
    family
        Statistical tests in the whole run, for the Sidak correction (default: this BRDF's,
        3 per incidence).
    stream
        Which BRDF of a run this is (independent draws per BRDF).

    Returns
    -------
    BRDFAudit

    Raises
    ------
    LightlabError
        No sample/pdf; a user pdf raising, returning NaN/Inf or the wrong shape; a bad angle.

    Examples
    --------
    Lambert sampled by the cosine, and the same sampler with a pdf of the wrong normalisation:

    >>> class Cosine:
    ...     def eval(self, wi, wo):
    ...         return np.full(len(wi), 0.5 / np.pi)
    ...     def sample(self, u1, u2, wi):
    ...         r, phi = np.sqrt(u1), 2 * np.pi * u2
    ...         return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], axis=-1)
    ...     def pdf(self, wi, wo):
    ...         return wo[:, 2] / np.pi
    >>> a = audit_brdf(wrap_brdf(Cosine()), angles_deg=(0, 60), samples=100_000)
    >>> a.passed, a.tests_run, round(a.incidences[1].mean_weight[0], 12)
    (True, 8, 0.5)
    >>> class Halved(Cosine):
    ...     def pdf(self, wi, wo):
    ...         return wo[:, 2] / (2 * np.pi)
    >>> b = audit_brdf(wrap_brdf(Halved()), angles_deg=(0,), samples=100_000)
    >>> b.passed, [t.test for _, t in b.failures()]
    (False, ['pdf_integral', 'mean_weight'])
    """
    t0 = time.perf_counter()
    s = brdf if isinstance(brdf, Sampled) else sampled_brdf(brdf)
    angles = _check_angles(angles_deg)
    if samples < 1:
        raise LightlabError(f"samples must be >= 1, got {samples}")
    grid = grid or HemisphereGrid()
    family = family or len(STATISTICAL_TESTS) * len(angles)
    alpha = sidak_alpha(SIGNIFICANCE, family)
    z_limit = z_critical(alpha)
    rho, err = directional_albedo(s.analysable, np.radians(np.asarray(angles)))
    rho = np.asarray(rho, dtype=float).reshape(len(angles), -1)
    err = np.asarray(err, dtype=float).reshape(len(angles), -1)
    rows = []
    for k, deg in enumerate(angles):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(stream, k))))
        rows.append(_audit_incidence(s, deg, samples, rng, grid, alpha, z_limit, rho[k], err[k]))
    return BRDFAudit(s.name, s.params, tuple(rows), samples, seed, grid, alpha, z_limit, family,
                     time.perf_counter() - t0, any(i.test("sample_weight") is not None for i in rows))


def audit_mitsuba(cases: Sequence[tuple[str, Mapping[str, Any]]] | None = None, angles_deg: Sequence[float] = INCIDENCES_DEG,
                  samples: int = SAMPLES, seed: int = 0, grid: HemisphereGrid | None = None) -> list[BRDFAudit]:
    """The sampling audit of Mitsuba's own BSDFs (default :data:`AUDIT_CASES`), one Sidak family
    over all of them. Needs Mitsuba with a variant set (``mitsuba_setup``)."""
    cases = list(cases or AUDIT_CASES)
    angles = _check_angles(angles_deg)
    family = len(STATISTICAL_TESTS) * len(angles) * len(cases)
    return [audit_brdf(MitsubaBSDF(name, dict(spec)), angles, samples, seed, grid, family, stream=k)
            for k, (name, spec) in enumerate(cases)]


def verdict_line(audits: Sequence[BRDFAudit], command: str) -> str:
    """The last line of a run: ``<command>: PASS: N of N tests ...`` or ``<command>: FAIL: k of N
    tests failed: <test> at <where> (<the worst, with its direction>); ...``."""
    total = sum(a.tests_run for a in audits)
    failures = [(a, i, t) for a in audits for i, t in a.failures()]
    many = len(audits) > 1
    if not failures:
        a0 = audits[0]
        angles = ", ".join(f"{i.theta_deg:g}" for i in a0.incidences)
        what = f"{len(audits)} BSDFs at" if many else "at"
        return (f"{command}: PASS: {total} of {total} tests {what} {angles} deg ({a0.samples:,} samples each; "
                f"the {a0.family} statistical ones at family-wise significance {SIGNIFICANCE:g})")
    parts = []
    for key, label in TESTS.items():
        mine = [(a, i, t) for a, i, t in failures if t.test == key]
        if not mine:
            continue
        a, i, t = max(mine, key=lambda x: x[2].severity)
        who = f"{a.brdf} at " if many else ""
        count = f"{len(mine)} of {sum(1 for b in audits for j in b.incidences if j.test(key) is not None)}"
        parts.append(f"{label} failed {count} (worst: {who}theta_i {i.theta_deg:g} deg: {t.detail})")
    return f"{command}: FAIL: {len(failures)} of {total} tests: " + "; ".join(parts)
