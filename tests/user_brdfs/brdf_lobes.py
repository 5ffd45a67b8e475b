"""User BRDF fixtures that work: planted energy gains, a non-reciprocal and a negative BRDF, RGB
output, hints, and delegates to built-in BRDFs (so the generic quadrature can be checked against
closed forms). Loaded by tests/physics/test_user_brdfs.py and tests/checks/test_energy.py as
``tests/user_brdfs/brdf_lobes.py:ClassName``."""

import math

import numpy as np


def _mirror_cos(wi, wo):
    """r.wo for the mirror direction r = (-wi_x, -wi_y, wi_z), as 1 - |r - wo|^2 / 2."""
    d = np.stack([-wi[:, 0] - wo[:, 0], -wi[:, 1] - wo[:, 1], wi[:, 2] - wo[:, 2]], axis=-1)
    return 1.0 - 0.5 * np.sum(d * d, axis=-1)


class ScaledModifiedPhong:
    """scale x the modified Phong lobe (m + 2) / (2 pi) max(r.wo, 0)^m: albedo = scale at normal
    incidence (Lafortune & Willems 1994), so scale > 1 gains energy there."""

    def __init__(self, exponent=20.0, scale=1.05):
        self.m = float(exponent)
        self.scale = float(scale)

    def eval(self, wi, wo):
        c = np.maximum(_mirror_cos(wi, wo), 0.0)
        return self.scale * (self.m + 2.0) / (2.0 * math.pi) * c**self.m


class GrazingGain:
    """A Lambertian surface whose reflectance depends on the incidence only:
    kd(theta_i) = kd + gain exp(-((theta_i - peak) / width)^2), so rho(theta_i) = kd(theta_i),
    1.2 at 85 degrees with the defaults (a planted gain at grazing incidence)."""

    def __init__(self, kd=0.8, gain=0.4, peak_deg=85.0, width_deg=3.0):
        self.kd, self.gain = float(kd), float(gain)
        self.peak, self.width = math.radians(peak_deg), math.radians(width_deg)

    def albedo(self, theta_i):
        return self.kd + self.gain * np.exp(-(((theta_i - self.peak) / self.width) ** 2))

    def eval(self, wi, wo):
        theta_i = np.arctan2(np.hypot(wi[:, 0], wi[:, 1]), wi[:, 2])
        return self.albedo(theta_i) / math.pi + 0.0 * wo[:, 2]


class NonReciprocal:
    """kd / pi (1 + skew (cos theta_i - cos theta_o)): not reciprocal by 2 skew kd/pi |dz|."""

    def __init__(self, kd=0.5, skew=0.5):
        self.kd, self.skew = float(kd), float(skew)

    def eval(self, wi, wo):
        return self.kd / math.pi * (1.0 + self.skew * (wi[:, 2] - wo[:, 2]))


class NegativeDip:
    """kd / pi (4 cos theta_o - 1): negative for cos theta_o < 1/4 (a finding, not an error);
    albedo kd / pi (4 (2 pi / 3) - pi) = 5 kd / 3 at every incidence."""

    def __init__(self, kd=0.5):
        self.kd = float(kd)

    def eval(self, wi, wo):
        return self.kd / math.pi * (4.0 * wo[:, 2] - 1.0) + 0.0 * wi[:, 2]


class RGBPhong:
    """kd / pi + ks (m + 2) / (2 pi) max(r.wo, 0)^m per channel, (N, 3) output."""

    def __init__(self, kd=(0.1, 0.2, 0.3), ks=(0.5, 0.4, 0.3), exponent=50.0):
        self.kd = np.broadcast_to(np.asarray(kd, float), (3,))
        self.ks = np.broadcast_to(np.asarray(ks, float), (3,))
        self.m = float(exponent)

    def eval(self, wi, wo):
        lobe = (self.m + 2.0) / (2.0 * math.pi) * np.maximum(_mirror_cos(wi, wo), 0.0) ** self.m
        return self.kd / math.pi + self.ks * lobe[:, None]


class HintedPhong:
    """Modified Phong with every optional part of the protocol: lobe_axis, lobe_width, sample, pdf."""

    def __init__(self, exponent=1e5):
        self.m = float(exponent)
        self.lobe_width = 1.0 / math.sqrt(self.m)

    def eval(self, wi, wo):
        c = np.clip(_mirror_cos(wi, wo), 0.0, 1.0)
        with np.errstate(divide="ignore"):
            return (self.m + 2.0) / (2.0 * math.pi) * np.exp(self.m * np.log1p(-(1.0 - c)))

    def lobe_axis(self, wi):
        return wi * np.array([-1.0, -1.0, 1.0])

    def sample(self, u1, u2, wi):
        """Phong-lobe sampling around r: cos alpha = u1^(1/(m+1)), phi = 2 pi u2."""
        r = self.lobe_axis(wi)
        cos_a = u1 ** (1.0 / (self.m + 1.0))
        sin_a = np.sqrt(np.maximum(1.0 - cos_a * cos_a, 0.0))
        t = np.where(np.abs(r[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        e1 = np.cross(r, t)
        e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
        e2 = np.cross(r, e1)
        phi = 2.0 * math.pi * u2
        return (cos_a[:, None] * r + sin_a[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))

    def pdf(self, wi, wo):
        c = np.clip(_mirror_cos(wi, wo), 0.0, 1.0)
        return (self.m + 1.0) / (2.0 * math.pi) * c**self.m


class BuiltinDelegate:
    """A built-in lightlab BRDF behind the user protocol (RGB output): the generic quadrature
    then integrates it, and its closed forms check that quadrature."""

    def __init__(self, name="modified-phong", **params):
        from lightlab.physics.brdfs import make_brdf

        self.brdf = make_brdf(name, **params)

    def eval(self, wi, wo):
        return self.brdf.eval(wi, wo)


class GreyDelegate(BuiltinDelegate):
    """The same with (N,) output."""

    def eval(self, wi, wo):
        return self.brdf.eval(wi, wo)[:, 1]
