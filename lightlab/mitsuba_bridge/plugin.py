"""
lightlab BRDFs as Mitsuba BSDFs
===============================

A Python ``mi.BSDF`` that evaluates a lightlab BRDF's own formula, so a BRDF is written once and
runs in both renderers. The formula (:meth:`lightlab.physics.brdfs.base.BRDF.lobe`) is written against the
array namespace of :mod:`lightlab.physics.arrays`; :class:`DrJitNamespace` here implements that namespace with Dr.Jit,
so the same code is traced into Mitsuba's JIT kernels (float32).

- ``eval`` returns f cos(theta_o) (Mitsuba's convention), zero unless both directions are above the
  horizon (one-sided, like lightlab's shapes).
- ``sample`` draws cosine-weighted directions (pdf cos(theta_o)/pi) and returns f cos/pdf: exact for
  the diffuse part; noisier for sharp lobes, but unbiased. Delta lights are sampled by the
  integrator itself, so images lit by them do not depend on this sampling.
- A portable user BRDF (:class:`lightlab.physics.brdfs.user.UserBRDF` whose ``eval`` takes ``xp``)
  runs through the same mechanism: its ``eval(wi, wo, xp)`` is traced with the Dr.Jit namespace
  (:class:`DrJitNamespace`), and its own ``sample(u1, u2, wi, xp)`` and ``pdf(wi, wo, xp)``, when it has both, replace
  the cosine-weighted sampling (``pdf`` then also serves Mitsuba's multiple importance sampling).
  A numpy-only user BRDF cannot run here (:attr:`UserBRDF.numpy_only`; the translation refuses it).

References: Mitsuba 3 documentation, "Custom plugins in Python" (mi.register_bsdf); the facts file of
this project (eval must include cos theta_o; m_flags and m_components must be set).

- :func:`register`, :func:`bsdf_object`, :class:`DrJitNamespace`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lightlab.physics.arrays import Vec3
from lightlab.physics.brdfs.user import UserBRDF

__all__ = ["register", "bsdf_object", "DrJitNamespace", "PLUGIN_NAME"]

PLUGIN_NAME = "lightlab_brdf"
"""Name the plugin is registered under."""


class DrJitNamespace:
    """Dr.Jit as an array namespace for lightlab's formulas (same names as :data:`lightlab.physics.arrays.NUMPY`)."""

    name = "drjit"
    pi = math.pi

    def __init__(self) -> None:
        import drjit as dr

        self.sqrt = dr.sqrt
        self.exp = dr.exp
        self.power = dr.power
        self.maximum = dr.maximum
        self.minimum = dr.minimum
        self.abs = dr.abs
        self.clip = dr.clip
        self.erf = dr.erf
        self.sin = dr.sin
        self.cos = dr.cos
        self._dr = dr

    def where(self, c: Any, a: Any, b: Any) -> Any:
        return self._dr.select(c, a, b)

    def log1p(self, x: Any) -> Any:
        # Dr.Jit has no log1p. log(1 + x) computed plainly loses m ulp in cos^m near the peak;
        # with u = 1 + x rounded, log(u) * x / (u - 1) is accurate to a few ulp (Goldberg 1991,
        # "What every computer scientist should know about floating-point arithmetic", thm. 4)
        dr = self._dr
        u = 1.0 + x
        return dr.select(u == 1.0, x, dr.log(u) * x / (u - 1.0))


_NAMESPACE: dict[str, Any] = {}
"""The Dr.Jit namespace, the plugin class of each variant, and the user BRDFs already checked under it."""


def _drjit() -> DrJitNamespace:
    if "ns" not in _NAMESPACE:
        _NAMESPACE["ns"] = DrJitNamespace()
    return _NAMESPACE["ns"]


def register(mi: Any) -> None:
    """Register the plugin with the active variant (idempotent per variant)."""
    import drjit as dr

    class LightlabBSDF(mi.BSDF):
        def __init__(self, props: Any) -> None:
            mi.BSDF.__init__(self, props)
            self.brdf = None
            self.textures: dict[str, Any] = {}
            flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            self.m_flags = flags
            self.m_components = [flags]

        def _f(self, si: Any, wi: Any, wo: Any) -> Any:
            b = self.brdf
            if isinstance(b, UserBRDF):  # the user's portable eval is the whole BRDF
                f = b.formula(Vec3(wi.x, wi.y, wi.z), Vec3(wo.x, wo.y, wo.z), _drjit())
                if isinstance(f, (tuple, list)):
                    return mi.Color3f(*f)
                return mi.Spectrum(f)
            tex = self.textures
            if tex:  # spectral variants: kd and ks are spectra, evaluated at the ray's wavelengths
                f = tex["kd"].eval(si) / math.pi
                if b.has_lobe:
                    f = f + tex["ks"].eval(si) * b.lobe(Vec3(wi.x, wi.y, wi.z), Vec3(wo.x, wo.y, wo.z), _drjit())
                return f
            f = mi.Color3f(*[k / math.pi for k in b.kd])
            if b.has_lobe and any(b.ks):
                lobe = b.lobe(Vec3(wi.x, wi.y, wi.z), Vec3(wo.x, wo.y, wo.z), _drjit())
                f = f + mi.Color3f(*b.ks) * lobe
            return f

        def _user_sampling(self) -> bool:
            return isinstance(self.brdf, UserBRDF) and self.brdf.samples_with_xp

        def _pdf(self, si: Any, wo: Any) -> Any:
            """The solid-angle pdf of wo: the user's own, else cosine-weighted."""
            if self._user_sampling():
                wi = si.wi
                return self.brdf.pdf_formula(Vec3(wi.x, wi.y, wi.z), Vec3(wo.x, wo.y, wo.z), _drjit())
            return mi.warp.square_to_cosine_hemisphere_pdf(wo)

        def sample(self, ctx: Any, si: Any, sample1: Any, sample2: Any, active: Any = True) -> Any:
            cos_i = mi.Frame3f.cos_theta(si.wi)
            bs = dr.zeros(mi.BSDFSample3f)
            if self._user_sampling():  # the user's sample(u1, u2, wi, xp), its pdf(wi, wo, xp)
                wi = si.wi
                wo = self.brdf.sample_formula(sample2.x, sample2.y, Vec3(wi.x, wi.y, wi.z), _drjit())
                bs.wo = dr.normalize(mi.Vector3f(wo.x, wo.y, wo.z))
            else:
                bs.wo = mi.warp.square_to_cosine_hemisphere(sample2)
            bs.pdf = self._pdf(si, bs.wo)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            bs.sampled_component = mi.UInt32(0)
            ok = (cos_i > 0) & (bs.pdf > 0) & (mi.Frame3f.cos_theta(bs.wo) > 0)
            value = self._f(si, si.wi, bs.wo) * mi.Frame3f.cos_theta(bs.wo) / dr.maximum(bs.pdf, 1e-30)
            bs.pdf = dr.select(ok, bs.pdf, 0.0)
            bs.wo = dr.select(ok, bs.wo, mi.Vector3f(0.0, 0.0, 1.0))  # a failed sample: no NaN direction
            return bs, dr.select(ok, value, 0.0)

        def eval(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            cos_i = mi.Frame3f.cos_theta(si.wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            return dr.select((cos_i > 0) & (cos_o > 0), self._f(si, si.wi, wo) * cos_o, 0.0)

        def pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            cos_i = mi.Frame3f.cos_theta(si.wi)
            cos_o = mi.Frame3f.cos_theta(wo)
            return dr.select((cos_i > 0) & (cos_o > 0), self._pdf(si, wo), 0.0)

        def eval_pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def traverse(self, callback: Any) -> None:
            pass

        def to_string(self) -> str:
            return f"LightlabBSDF[{self.brdf!r}]"

    mi.register_bsdf(PLUGIN_NAME, lambda props: LightlabBSDF(props))
    _NAMESPACE[f"class:{mi.variant()}"] = LightlabBSDF


def bsdf_object(mi: Any, brdf: Any, textures: dict[str, Any] | None = None) -> Any:
    """A Mitsuba BSDF instance evaluating ``brdf`` (register first: :func:`register`).

    ``textures``: in spectral variants, Mitsuba spectrum objects for ``kd`` and ``ks`` (evaluated at
    the sampled wavelengths in place of the BRDF's RGB values). A portable user BRDF is first run once
    with the Dr.Jit namespace and compared with numpy (:meth:`UserBRDF.check_namespace`): a mistake
    is one line (:class:`lightlab.errors.LightlabError`), not an exception from inside a render."""
    key = f"class:{mi.variant()}"
    if key not in _NAMESPACE:  # the variant changed since registration (a class per variant)
        register(mi)
    if isinstance(brdf, UserBRDF):
        checked = f"checked:{mi.variant()}:{id(brdf)}"
        if _NAMESPACE.get(checked) is not brdf:
            brdf.check_namespace(_drjit(), mi.Float, lambda v: np.asarray(v, dtype=float),
                                 f"in Mitsuba ({mi.variant()}, the Dr.Jit namespace)")
            _NAMESPACE[checked] = brdf
    cls = _NAMESPACE[key]
    obj = cls(mi.Properties(PLUGIN_NAME))
    obj.brdf = brdf
    obj.textures = dict(textures or {})
    return obj
