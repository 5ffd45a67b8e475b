"""User BRDF fixtures for the sampling audit (``lightlab audit``, :mod:`lightlab.checks.audit`):
correct samplers with exact pdfs, and planted sampling bugs, each a realistic mistake in a correct
reference. Loaded as ``tests/user_brdfs/brdf_sampling.py:ClassName`` by tests/checks/test_audit.py
and tests/cli/test_audit_cli.py.

References (the correct ones):

- ``GGXVisible``: GGX (Trowbridge-Reitz) with F = 1 and the separable Smith G1, sampled from the
  distribution of visible normals (E. Heitz, "Sampling the GGX Distribution of Visible Normals",
  JCGT 7(4), 2018): h ~ D_wi(h) = G1(wi) max(0, wi.h) D(h) / cos(theta_i), wo = reflect(wi, h), so
  pdf(wi, wo) = D_wi(h) / (4 wo.h) = G1(wi) D(h) / (4 cos(theta_i)) and the weight
  f cos(theta_o) / pdf = G1(wo). A reflected direction below the horizon is a failed sample.
  Its pdf is not symmetric in (wi, wo) (G1(wi) / cos(theta_i)), so swapping them is observable.
- ``PhongLobe``: the modified Phong BRDF (n + 2) / (2 pi) (r.wo)^n (Lafortune & Willems 1994)
  sampled from the Phong lobe around the mirror direction r, pdf (n + 1) / (2 pi) (r.wo)^n
  (samples below the horizon fail).
- ``UniformHemisphere`` and ``CosineHemisphere``: Lambert (kd / pi) sampled uniformly over the
  hemisphere (pdf 1 / (2 pi)) and by the cosine (pdf cos(theta_o) / pi), for tests whose expected
  counts are closed forms.

Planted faults (each fails the audit):

- ``GGXMissingJacobian``: the pdf of the half vector D_wi(h) returned as the pdf of wo (the
  reflection's Jacobian 1 / (4 wo.h) forgotten): the wrong shape and normalisation.
- ``GGXSwappedPdf``: ``pdf(wo, wi)`` in place of ``pdf(wi, wo)``: pbrt-v4 fixed this bug class
  in its microfacet PDFs (the visible-normal density is that of the incident direction).
- ``GGXScaledPdf``: the correct pdf times 0.9 (integrates to 0.9 of the valid samples' fraction).
- ``PhongWrongNormalisation``: the lobe's pdf normalised like the BRDF, (n + 2) / (2 pi) in
  place of (n + 1) / (2 pi): integrates to (n + 2) / (n + 1) of what the sampler delivers.
"""

import math

import numpy as np


def _normalise(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


class GGXVisible:
    """GGX, F = 1, separable Smith G1; exact visible-normal sampling (Heitz 2018) and its pdf."""

    def __init__(self, alpha=0.3):
        self.alpha = float(alpha)

    # -- the microfacet model ------------------------------------------------------------------
    def D(self, h):
        """GGX normal distribution, 1/sr: alpha^2 / (pi ((alpha^2 - 1) cos^2 theta_h + 1)^2)."""
        a2 = self.alpha * self.alpha
        c2 = h[:, 2] ** 2
        return a2 / (math.pi * ((a2 - 1.0) * c2 + 1.0) ** 2)

    def G1(self, w):
        """Smith masking 2 / (1 + sqrt(1 + alpha^2 tan^2 theta))."""
        c2 = np.clip(w[:, 2] ** 2, 1e-300, 1.0)
        return 2.0 / (1.0 + np.sqrt(1.0 + self.alpha**2 * (1.0 - c2) / c2))

    def eval(self, wi, wo):
        h = _normalise(wi + wo)
        return self.D(h) * self.G1(wi) * self.G1(wo) / (4.0 * wi[:, 2] * wo[:, 2])

    # -- sampling ---------------------------------------------------------------------------------
    def sample_h(self, u1, u2, wi):
        """A visible normal for each wi (Heitz 2018, listing 1)."""
        a = self.alpha
        vh = _normalise(np.stack([a * wi[:, 0], a * wi[:, 1], wi[:, 2]], axis=-1))
        lensq = vh[:, 0] ** 2 + vh[:, 1] ** 2
        inv = 1.0 / np.sqrt(np.where(lensq > 0, lensq, 1.0))
        t1 = np.where((lensq > 0)[:, None], np.stack([-vh[:, 1] * inv, vh[:, 0] * inv, 0.0 * inv], axis=-1),
                      np.array([1.0, 0.0, 0.0]))
        t2 = np.cross(vh, t1)
        r = np.sqrt(u1)
        phi = 2.0 * math.pi * u2
        p1, p2 = r * np.cos(phi), r * np.sin(phi)
        s = 0.5 * (1.0 + vh[:, 2])
        p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
        p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
        nh = p1[:, None] * t1 + p2[:, None] * t2 + p3[:, None] * vh
        return _normalise(np.stack([a * nh[:, 0], a * nh[:, 1], np.maximum(nh[:, 2], 0.0)], axis=-1))

    def sample(self, u1, u2, wi):
        h = self.sample_h(u1, u2, wi)
        return 2.0 * _dot(wi, h)[:, None] * h - wi  # reflect wi about h (may fall below the horizon)

    def pdf_h(self, wi, h):
        """The density of visible normals D_wi(h) = G1(wi) max(0, wi.h) D(h) / cos(theta_i), 1/sr."""
        return self.G1(wi) * np.maximum(_dot(wi, h), 0.0) * self.D(h) / wi[:, 2]

    def pdf(self, wi, wo):
        h = _normalise(wi + wo)
        return self.pdf_h(wi, h) / (4.0 * _dot(wo, h))


class GGXMissingJacobian(GGXVisible):
    """Planted fault: the half vector's density returned as the pdf of wo (no 1 / (4 wo.h))."""

    def pdf(self, wi, wo):
        return self.pdf_h(wi, _normalise(wi + wo))


class GGXSwappedPdf(GGXVisible):
    """Planted fault: the pdf evaluated with wi and wo swapped."""

    def pdf(self, wi, wo):
        return GGXVisible.pdf(self, wo, wi)


class GGXScaledPdf(GGXVisible):
    """Planted fault: the pdf scaled by ``scale`` (0.9: it integrates to 0.9 of the truth)."""

    def __init__(self, alpha=0.3, scale=0.9):
        super().__init__(alpha)
        self.scale = float(scale)

    def pdf(self, wi, wo):
        return self.scale * GGXVisible.pdf(self, wi, wo)


def _mirror(wi):
    return wi * np.array([-1.0, -1.0, 1.0])


class PhongLobe:
    """Modified Phong (n + 2) / (2 pi) (r.wo)^n, sampled from the Phong lobe around the mirror
    direction: cos(alpha) = u1^(1 / (n + 1)), pdf (n + 1) / (2 pi) cos^n(alpha)."""

    def __init__(self, exponent=20.0):
        self.n = float(exponent)

    def _lobe(self, wi, wo):
        return np.maximum(_dot(_mirror(wi), wo), 0.0) ** self.n

    def eval(self, wi, wo):
        return (self.n + 2.0) / (2.0 * math.pi) * self._lobe(wi, wo)

    def sample(self, u1, u2, wi):
        r = _mirror(wi)
        cos_a = u1 ** (1.0 / (self.n + 1.0))
        sin_a = np.sqrt(np.maximum(0.0, 1.0 - cos_a * cos_a))
        helper = np.where((np.abs(r[:, 2]) < 0.9)[:, None], np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        e1 = _normalise(np.cross(r, helper))
        e2 = np.cross(r, e1)
        phi = 2.0 * math.pi * u2
        return cos_a[:, None] * r + sin_a[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)

    def pdf(self, wi, wo):
        return (self.n + 1.0) / (2.0 * math.pi) * self._lobe(wi, wo)


class PhongWrongNormalisation(PhongLobe):
    """Planted fault: the lobe's pdf normalised like the BRDF, (n + 2) / (2 pi)."""

    def pdf(self, wi, wo):
        return (self.n + 2.0) / (2.0 * math.pi) * self._lobe(wi, wo)


class UniformHemisphere:
    """Lambert kd / pi, sampled uniformly over the hemisphere: z = u1, pdf 1 / (2 pi)."""

    def __init__(self, kd=0.8):
        self.kd = float(kd)

    def eval(self, wi, wo):
        return np.full(wi.shape[0], self.kd / math.pi)

    def sample(self, u1, u2, wi):
        z = u1
        r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        phi = 2.0 * math.pi * u2
        return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)

    def pdf(self, wi, wo):
        return np.full(wi.shape[0], 0.5 / math.pi)


class CosineHemisphere(UniformHemisphere):
    """Lambert kd / pi, sampled by the cosine (Malley's method): z = sqrt(1 - u1), pdf cos / pi."""

    def sample(self, u1, u2, wi):
        r = np.sqrt(u1)
        phi = 2.0 * math.pi * u2
        return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1.0 - u1))], axis=-1)

    def pdf(self, wi, wo):
        return wo[:, 2] / math.pi


class NoPdf(UniformHemisphere):
    """A sampler without a pdf: nothing the audit can judge (bad input)."""

    pdf = None
