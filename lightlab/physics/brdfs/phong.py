"""
Phong
=====

Lobes around the mirror direction r of wi (r = 2 (n.wi) n - wi; in the local frame
r = (-wi_x, -wi_y, wi_z)), with cos alpha = r . wo:

- :class:`Phong` the classic, unnormalised ``(r.wo)^m`` (Phong 1975).
- :class:`ModifiedPhong` normalised ``(m + 2) / (2 pi) (r.wo)^m`` (Lafortune & Willems 1994,
  "Using the modified Phong reflectance model for physically based rendering"): directional albedo
  exactly 1 at normal incidence, tending to cos(theta_i) for large m (energy is lost where the
  horizon cuts the lobe).

Both are reciprocal: r.wo = 2 (n.wi)(n.wo) - wi.wo is symmetric in wi and wo.

``1 - cos alpha`` is computed as ``|r - wo|^2 / 2`` (exact for unit vectors), so ``(r.wo)^m`` keeps
full precision for huge m near the mirror direction.

Seed convention: the lecture's specular term ``ks (r.v)^m E_L`` has no cos(theta_i); as a BRDF
``f = ks (r.v)^m`` the renderer multiplies by cos(theta_i) like every other BRDF (physical units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from lightlab.physics.arrays import NUMPY, Vec3
from lightlab.physics.brdfs.base import BRDF, as_parameter, scaled_pow_cosine

__all__ = ["Phong", "ModifiedPhong", "one_minus_cos_mirror"]


def one_minus_cos_mirror(wi: Vec3, wo: Vec3) -> Any:
    """``1 - r.wo`` for r the mirror direction of wi, as ``|r - wo|^2 / 2`` (no cancellation).

    Examples
    --------
    >>> float(one_minus_cos_mirror(Vec3(0.6, 0.0, 0.8), Vec3(-0.6, 0.0, 0.8)))
    0.0
    >>> float(one_minus_cos_mirror(Vec3(0.0, 0.0, 1.0), Vec3(1.0, 0.0, 0.0)))
    1.0
    """
    dx = -wi.x - wo.x
    dy = -wi.y - wo.y
    dz = wi.z - wo.z
    return 0.5 * (dx * dx + dy * dy + dz * dz)


def check_exponent(m: Any) -> float:
    """The lobe exponent m as a float parameter (finite, >= 0; a clear ValueError otherwise)."""
    return as_parameter(m, "exponent")


@dataclass(frozen=True)
class Phong(BRDF):
    """Classic Phong lobe, f = kd / pi + ks (r.wo)^m (unnormalised: gains energy for small m).

    Parameters
    ----------
    exponent
        Phong exponent m >= 0 (any float, e.g. 1e6).

    Examples
    --------
    >>> import numpy as np
    >>> float(Phong(exponent=10).eval_grey([0.6, 0, 0.8], [-0.6, 0, 0.8]))  # mirror direction
    1.0
    """

    exponent: float = 32.0

    name: ClassVar[str] = "phong"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "exponent", check_exponent(self.exponent))

    def normalisation(self) -> float:
        """Factor in front of ``(r.wo)^m``: 1 for the classic model."""
        return 1.0

    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """``C (r.wo)^m`` (1/sr), 0 where r.wo <= 0."""
        return scaled_pow_cosine(self.normalisation(), one_minus_cos_mirror(wi, wo), self.exponent, xp)


@dataclass(frozen=True)
class ModifiedPhong(Phong):
    """Energy-normalised Phong, f = kd / pi + ks (m + 2) / (2 pi) (r.wo)^m.

    Examples
    --------
    >>> import numpy as np
    >>> float(ModifiedPhong(exponent=0).eval_grey([0, 0, 1.0], [0.6, 0, 0.8])) * np.pi  # m = 0: 1/pi
    1.0
    """

    name: ClassVar[str] = "modified-phong"

    def normalisation(self) -> float:
        """(m + 2) / (2 pi): albedo 1 at normal incidence (Lafortune & Willems 1994)."""
        return (self.exponent + 2.0) / (2.0 * math.pi)
