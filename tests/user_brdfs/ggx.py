"""A portable user BRDF: GGX written once against the array namespace ``xp``.

The example of the portable protocol of :mod:`lightlab.physics.brdfs.user`: lightlab calls every
method with ``xp`` = numpy (directions as :class:`lightlab.physics.arrays.Vec3` of (N,) arrays),
Mitsuba's plugin with its Dr.Jit namespace (components ``mi.Float``), so one formula runs in both
renderers. Only ``xp``'s functions, arithmetic and Python floats are used: no ``np.`` calls, no
Python ``if`` on array values.

The microfacet model (Walter, Marschner, Li & Torrance 2007, "Microfacet models for refraction
through rough surfaces", eqs. 33 and 34; Heitz 2014, "Understanding the masking-shadowing function"):

- D(h) = alpha^2 / (pi ((alpha^2 - 1) cos^2 theta_h + 1)^2), the GGX (Trowbridge-Reitz) distribution
  of normals, normalised so that the integral of D(h) cos theta_h over the hemisphere is 1;
- G1(v) = 2 cos theta_v / (cos theta_v + sqrt(alpha^2 + (1 - alpha^2) cos^2 theta_v)), Smith's
  exact masking for GGX, separable: G = G1(wi) G1(wo);
- F = 1 (a perfect mirror microsurface), so f = D G1(wi) G1(wo) / (4 cos theta_i cos theta_o).

Sampling draws h from D(h) cos theta_h exactly (tan^2 theta_h = alpha^2 u1 / (1 - u1),
phi = 2 pi u2) and reflects wi about it; the solid-angle pdf of wo is
D(h) cos theta_h / (4 |wo.h|) (the Jacobian of the reflection, Walter et al. eq. 14).

Loaded as ``tests/user_brdfs/ggx.py:GGX`` (``--param alpha=0.3``; ``lightlab energy ... --furnace``)
and by the scene ``tests/user_brdfs/ggx_sphere.toml``.
"""

import math

from lightlab.physics.arrays import NUMPY, Vec3


class GGX:
    """GGX with separable Smith masking and F = 1; ``alpha`` the roughness (> 0)."""

    def __init__(self, alpha=0.3):
        alpha = float(alpha)
        if not (math.isfinite(alpha) and alpha > 0.0):
            raise ValueError(f"alpha must be finite and > 0, got {alpha}")
        self.alpha = alpha

    def D(self, cos_h, xp=NUMPY):
        """The GGX distribution of normals (1/sr) at cos theta_h."""
        a2 = self.alpha * self.alpha
        t = (a2 - 1.0) * cos_h * cos_h + 1.0
        return a2 / (xp.pi * t * t)

    def G1_over_cos(self, c, xp=NUMPY):
        """G1(v) / cos theta_v = 2 / (c + sqrt(alpha^2 + (1 - alpha^2) c^2)): finite at grazing."""
        a2 = self.alpha * self.alpha
        return 2.0 / (c + xp.sqrt(a2 + (1.0 - a2) * c * c))

    def _cos_h(self, wi, wo, xp):
        """cos theta_h of the half vector h = (wi + wo) / |wi + wo|."""
        hx, hy, hz = wi.x + wo.x, wi.y + wo.y, wi.z + wo.z
        return hz / xp.sqrt(hx * hx + hy * hy + hz * hz)

    def eval(self, wi, wo, xp=NUMPY):
        """f = D(h) G1(wi) G1(wo) / (4 cos theta_i cos theta_o), 1/sr (grey)."""
        cos_h = self._cos_h(wi, wo, xp)
        return 0.25 * self.D(cos_h, xp) * self.G1_over_cos(wi.z, xp) * self.G1_over_cos(wo.z, xp)

    def sample(self, u1, u2, wi, xp=NUMPY):
        """wo: h drawn from D(h) cos theta_h, then wi mirrored about h."""
        a2 = self.alpha * self.alpha
        # tan^2 theta_h = a2 u1 / (1 - u1): cos^2 theta_h = (1 - u1) / (1 - u1 + a2 u1)
        denominator = 1.0 - u1 + a2 * u1
        cos_h = xp.sqrt((1.0 - u1) / denominator)
        sin_h = xp.sqrt(a2 * u1 / denominator)
        phi = 2.0 * xp.pi * u2
        hx, hy, hz = sin_h * xp.cos(phi), sin_h * xp.sin(phi), cos_h
        wi_h = wi.x * hx + wi.y * hy + wi.z * hz
        return Vec3(2.0 * wi_h * hx - wi.x, 2.0 * wi_h * hy - wi.y, 2.0 * wi_h * hz - wi.z)

    def pdf(self, wi, wo, xp=NUMPY):
        """D(h) cos theta_h / (4 wo.h), 1/sr; 0 where the half vector faces down."""
        hx, hy, hz = wi.x + wo.x, wi.y + wo.y, wi.z + wo.z
        norm = xp.sqrt(hx * hx + hy * hy + hz * hz)
        cos_h = hz / xp.maximum(norm, 1e-30)
        wo_h = (wo.x * hx + wo.y * hy + wo.z * hz) / xp.maximum(norm, 1e-30)
        value = self.D(cos_h, xp) * cos_h / (4.0 * xp.maximum(wo_h, 1e-30))
        return xp.where((cos_h > 0.0) & (wo_h > 0.0), value, 0.0)
