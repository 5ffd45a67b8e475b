"""
Lambert
=======

The ideal diffuse BRDF f = kd / pi (1/sr): the radiance of the surface is the same in every
direction and equals ``kd E / pi`` (Lambert 1760).

- :class:`Lambert`
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from lightlab.physics.arrays import NUMPY, Vec3
from lightlab.physics.brdfs.base import BRDF

__all__ = ["Lambert"]


@dataclass(frozen=True)
class Lambert(BRDF):
    """Ideal diffuse reflector, f = kd / pi.

    Parameters
    ----------
    kd
        Reflectance (albedo), dimensionless, scalar or RGB; default 1 (a white furnace surface).

    Examples
    --------
    >>> import numpy as np
    >>> f = Lambert(kd=0.5).eval([0, 0, 1.0], [0.6, 0, 0.8])
    >>> bool(np.allclose(f, 0.5 / np.pi))
    True
    """

    kd: Any = 1.0
    ks: Any = 0.0

    name: ClassVar[str] = "lambert"
    has_lobe: ClassVar[bool] = False

    def lobe(self, wi: Vec3, wo: Vec3, xp: Any = NUMPY) -> Any:
        """Lambert has no specular lobe: 0."""
        return 0.0 * wi.z
