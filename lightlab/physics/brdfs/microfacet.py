"""
Microfacet BRDFs: the common parameters
=======================================

:class:`Microfacet` is the base of lightlab's single-scattering microfacet BRDFs
(:mod:`~lightlab.physics.brdfs.beckmann`, :mod:`~lightlab.physics.brdfs.ggx`),

.. math:: f = k_d / \\pi + k_s \\, F(\\omega_i \\cdot h) \\, D(h) \\, G_2(\\omega_i, \\omega_o) / (4 \\cos\\theta_i \\cos\\theta_o),

h = (wi + wo) / |wi + wo| (Walter et al. 2007, "Microfacet models for refraction through rough
surfaces", eq. 20). It holds the roughness ``alpha`` and the Fresnel option (``fresnel``, ``f0``,
``eta``, ``k``: :mod:`lightlab.physics.brdfs.fresnel`); each family supplies D and G2.

wi.h is computed as |wi + wo| / 2 (for unit vectors wi.h = wo.h = |wi + wo| / 2), from the same
unnormalised half vector the families build D from.

- :class:`Microfacet`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from lightlab.physics.arrays import NUMPY
from lightlab.physics.brdfs.base import BRDF, as_parameter
from lightlab.physics.brdfs.fresnel import FRESNEL_MODES, check_fresnel, fresnel_reflectance

__all__ = ["Microfacet"]


@dataclass(frozen=True)
class Microfacet(BRDF):
    """Roughness and Fresnel option of a microfacet BRDF (a base class: no lobe of its own).

    Parameters
    ----------
    alpha
        Roughness, > 0 (the RMS slope for Beckmann; the GGX width parameter).
    fresnel
        ``"none"`` (F = 1, the default), ``"schlick"`` (with ``f0``) or ``"conductor"`` (with ``eta``
        and ``k``), evaluated at cos = wi.h.
    f0
        Schlick's reflectance at normal incidence, scalar or RGB in [0, 1].
    eta, k
        The conductor's complex index of refraction eta + i k, scalar or RGB, >= 0.
    """

    alpha: float = 0.1
    fresnel: str = "none"
    f0: Any = None
    eta: Any = None
    k: Any = None

    choices: ClassVar[dict[str, tuple[str, ...]]] = {"fresnel": FRESNEL_MODES}
    """String-valued parameters and their allowed values."""
    rgb_parameters: ClassVar[tuple[str, ...]] = ("f0", "eta", "k")
    """Parameters given as a scalar or an RGB triple that are not colours of light (no spectra)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "alpha", as_parameter(self.alpha, "alpha", positive=True))
        mode, f0, eta, k = check_fresnel(self.fresnel, self.f0, self.eta, self.k)
        for name, value in (("fresnel", mode), ("f0", f0), ("eta", eta), ("k", k)):
            object.__setattr__(self, name, value)

    @property
    def params(self) -> dict[str, Any]:
        """The parameters as plain Python values, leaving out the Fresnel ones when F = 1 (the default)
        and those the Fresnel mode does not use."""
        out = super().params
        if out.get("fresnel") == "none":
            del out["fresnel"]
        return {key: value for key, value in out.items() if value is not None}

    @property
    def is_achromatic(self) -> bool:
        """True when kd, ks and the Fresnel parameters are all grey."""
        return super().is_achromatic and all(v is None or len(set(v)) == 1 for v in (self.f0, self.eta, self.k))

    def with_fresnel(self, value: Any, cos_h: Any, xp: Any = NUMPY) -> Any:
        """``value * F(cos_h)``: ``value`` itself for F = 1, a tuple of three for a chromatic F.

        ``value`` is the lobe without F (zero where the lobe is), ``cos_h`` = wi.h."""
        F = fresnel_reflectance(self.fresnel, self.f0, self.eta, self.k, cos_h, xp)
        if F is None:
            return value
        if isinstance(F, tuple):
            return tuple(value * f for f in F)
        return value * F
