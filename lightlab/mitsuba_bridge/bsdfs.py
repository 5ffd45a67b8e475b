"""
Mitsuba's BSDFs as lightlab BRDFs
=================================

:class:`MitsubaBSDF` wraps one of Mitsuba's own BSDFs (a ``mi.load_dict`` spec) so that lightlab
can measure it: ``eval(wi, wo)`` is Mitsuba's eval divided by cos(theta_o) (a BRDF, as lightlab's
energy engine integrates), :meth:`MitsubaBSDF.sample` and :meth:`MitsubaBSDF.pdf` are Mitsuba's
``sample`` (wo and the weight ``f cos / pdf``) and ``pdf`` on numpy arrays (the user-BRDF protocol's
``sample(u1, u2, wi)`` and ``pdf(wi, wo)``), and :meth:`MitsubaBSDF.sample_weights` gives the weights
of ``sample`` at one incidence. The sampling audit that runs on them is :mod:`lightlab.checks.audit`.

- :class:`MitsubaBSDF`, :func:`albedo_sampler`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from lightlab.mitsuba_bridge.runtime import mitsuba

__all__ = ["MitsubaBSDF", "albedo_sampler"]


class MitsubaBSDF:
    """A Mitsuba BSDF seen as a lightlab BRDF: ``eval(wi, wo)`` = Mitsuba's eval / cos(theta_o)."""

    def __init__(self, name: str, spec: dict):
        self.mi = mitsuba()
        self.name = name
        self.bsdf = self.mi.load_dict(spec)

    def _si(self, wi: np.ndarray):
        import drjit as dr

        mi = self.mi
        si = dr.zeros(mi.SurfaceInteraction3f, wi.shape[0])
        si.n = mi.Normal3f(0.0, 0.0, 1.0)
        si.sh_frame = mi.Frame3f(mi.Normal3f(0.0, 0.0, 1.0))
        si.wi = mi.Vector3f(*(wi[:, k].astype(np.float32) for k in range(3)))
        return si

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        wi = np.asarray(wi, dtype=float).reshape(-1, 3)
        wo = np.asarray(wo, dtype=float).reshape(-1, 3)
        out = np.empty((wi.shape[0], 3))
        step = 1 << 20
        for a in range(0, wi.shape[0], step):
            s = slice(a, a + step)
            v = self.bsdf.eval(self.mi.BSDFContext(), self._si(wi[s]),
                               self.mi.Vector3f(*(wo[s][:, k].astype(np.float32) for k in range(3))))
            out[s] = np.array(v, dtype=np.float64).reshape(3, -1).T
        cos = np.maximum(wo[:, 2], 1e-300)
        return np.where((wi[:, 2:3] > 0) & (wo[:, 2:3] > 0), out / cos[:, None], 0.0)

    def _vector(self, v: np.ndarray):
        return self.mi.Vector3f(*(v[:, k].astype(np.float32) for k in range(3)))

    def sample(self, u1: np.ndarray, u2: np.ndarray, wi: np.ndarray,
               u_lobe: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Mitsuba's ``bsdf.sample`` for (N,) uniforms and (N, 3) incidences, as numpy.

        Parameters
        ----------
        u1, u2
            The direction's two uniforms (Mitsuba's ``sample2``), in [0, 1).
        wi
            (N, 3) unit incidences in the local frame.
        u_lobe
            Mitsuba's ``sample1`` (the choice of a component); default ``u1``. The BSDFs lightlab
            audits have one component, which ignores it.

        Returns
        -------
        wo, weight
            (N, 3) sampled directions and (N, 3) weights f cos(theta_o) / pdf (RGB, float32
            arithmetic); a failed sample has weight 0.
        """
        u1, u2 = np.asarray(u1, dtype=float).ravel(), np.asarray(u2, dtype=float).ravel()
        wi = np.asarray(wi, dtype=float).reshape(-1, 3)
        u_lobe = u1 if u_lobe is None else np.asarray(u_lobe, dtype=float).ravel()
        wo = np.empty((wi.shape[0], 3))
        weight = np.empty((wi.shape[0], 3))
        step = 1 << 20
        for a in range(0, wi.shape[0], step):
            s = slice(a, a + step)
            bs, w = self.bsdf.sample(self.mi.BSDFContext(), self._si(wi[s]), self.mi.Float(u_lobe[s].astype(np.float32)),
                                     self.mi.Point2f(u1[s].astype(np.float32), u2[s].astype(np.float32)))
            wo[s] = bs.wo.numpy().T  # .numpy(): 10x faster than np.array(...) on 1e6 vectors
            weight[s] = w.numpy().T
        return wo, weight

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Mitsuba's ``bsdf.pdf`` (solid-angle density of ``sample``'s wo, 1/sr) for (N, 3) pairs, (N,)."""
        wi = np.asarray(wi, dtype=float).reshape(-1, 3)
        wo = np.asarray(wo, dtype=float).reshape(-1, 3)
        out = np.empty(wi.shape[0])
        step = 1 << 20
        for a in range(0, wi.shape[0], step):
            s = slice(a, a + step)
            out[s] = self.bsdf.pdf(self.mi.BSDFContext(), self._si(wi[s]), self._vector(wo[s])).numpy()
        return out

    def sample_weights(self, theta_i: float, n: int, seed: int = 0) -> np.ndarray:
        """Weights f cos / pdf of n samples (0 for failed samples), channel G."""
        rng = np.random.default_rng(seed)
        wi = np.tile([math.sin(theta_i), 0.0, math.cos(theta_i)], (n, 1))
        u1 = rng.random(n).astype(np.float32)
        u2 = rng.random((n, 2)).astype(np.float32)
        _, w = self.bsdf.sample(self.mi.BSDFContext(), self._si(wi), self.mi.Float(u1),
                                self.mi.Point2f(u2[:, 0], u2[:, 1]))
        return np.array(w, dtype=np.float64).reshape(3, -1)[1]


def albedo_sampler(mi: Any, bsdf: Any, theta: float, chunk_size: int = 1 << 20) -> Callable[[int, int], tuple[float, float]]:
    """An estimator of a Mitsuba BSDF's directional albedo at incidence ``theta`` (radians): the
    function ``(n, seed) -> (mean, standard deviation)`` of ``n`` sample weights f cos / pdf
    (channel G), drawn in chunks of ``chunk_size`` from Mitsuba's PCG32 with an opaque seed."""
    import drjit as dr

    def estimate(n: int, seed: int) -> tuple[float, float]:
        s1 = s2 = 0.0
        done = 0
        chunk = 0
        while done < n:
            m = min(chunk_size, n - done)
            # an opaque seed: a literal one would be baked into the kernel and recompile it every call
            state = dr.opaque(mi.UInt64, ((seed * 4096 + chunk) << 32) & ((1 << 64) - 1))
            rng = mi.PCG32(size=m, initstate=state)
            u1 = rng.next_float32()
            u2 = mi.Point2f(rng.next_float32(), rng.next_float32())
            si = dr.zeros(mi.SurfaceInteraction3f, m)
            si.n = mi.Normal3f(0.0, 0.0, 1.0)
            si.sh_frame = mi.Frame3f(mi.Normal3f(0.0, 0.0, 1.0))
            si.wi = mi.Vector3f(math.sin(theta), 0.0, math.cos(theta))
            _, w = bsdf.sample(mi.BSDFContext(), si, u1, u2)
            g = np.array(w.y, dtype=np.float64)  # channel G; converting synchronises
            s1 += float(g.sum())
            s2 += float(np.dot(g, g))
            done += m
            chunk += 1
        mean = s1 / n
        return mean, math.sqrt(max(s2 / n - mean * mean, 0.0))

    return estimate
