"""
Scene schema
============

Validated, frozen value types of a scene file. Everything here is already checked (finite, in
range, unit vectors normalised); renderers take it as it is.

- :class:`Scene` the whole file; :class:`Camera`; :class:`Probe`; :class:`AreaLight`.
- :class:`SpectralColour` a light's or a surface's colour given as a spectrum (spectral scenes).
- Shapes: :class:`Rectangle`, :class:`Disk`, :class:`Sphere`, :class:`Mesh`, each with its BRDF.
- :func:`orthonormal_basis` the tangent frame used for rectangles (shared with the Mitsuba bridge).

Lights, fog and BRDFs are the physics core's own types (:mod:`lightlab.physics.lights`,
:mod:`lightlab.physics.fog`, :mod:`lightlab.physics.brdfs`).
"""

from __future__ import annotations

import functools

import math
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from lightlab.physics.brdfs import BRDF
from lightlab.physics.fog import ExponentialFog, LinearFog
from lightlab.physics.lights import AmbientLight, DirectionalLight, PointLight, SpotLight
from lightlab.scene.mesh import TriangleMesh

if TYPE_CHECKING:  # the colour module (colour-science) is imported only by scenes that use spectra
    from lightlab.physics.colour import Spectrum

__all__ = [
    "Camera",
    "Rectangle",
    "Disk",
    "Sphere",
    "Mesh",
    "Shape",
    "AreaLight",
    "Probe",
    "Scene",
    "SpectralColour",
    "SPECTRAL_FIELDS",
    "LIGHT_COLOUR_FIELDS",
    "orthonormal_basis",
]

Vector = tuple[float, float, float]


def orthonormal_basis(n: Vector) -> tuple[Vector, Vector]:
    """Two unit tangents (s, t) with s x t = n for a unit normal n.

    Duff et al. 2017, "Building an orthonormal basis, revisited" (branchless, no singularity).

    Examples
    --------
    >>> s, t = orthonormal_basis((0.0, 0.0, 1.0))
    >>> s, t
    ((1.0, 0.0, -0.0), (0.0, 1.0, -0.0))
    """
    x, y, z = n
    sign = math.copysign(1.0, z)
    a = -1.0 / (sign + z)
    b = x * y * a
    s = (1.0 + sign * x * x * a, sign * b, -sign * x)
    t = (b, sign + y * y * a, -y)
    return s, t


@dataclass(frozen=True)
class Camera:
    """Perspective pinhole camera with a box pixel filter (Mitsuba's ``perspective`` + ``box``).

    Attributes
    ----------
    origin, target, up
        World position (m), a point it looks at, and the up direction.
    fov
        Horizontal field of view, degrees (Mitsuba's default ``fov_axis = "x"``).
    width, height
        Resolution in pixels; row 0 is the top of the image.
    spp
        Pixel-footprint samples: lightlab integrates each pixel's footprint with a deterministic
        ``k x k`` Gauss-Legendre rule, ``k = ceil(sqrt(spp))``; Mitsuba takes ``spp`` random samples.
    name
        Label (several cameras may view one scene).
    """

    origin: Vector
    target: Vector
    up: Vector = (0.0, 0.0, 1.0)
    fov: float = 40.0
    width: int = 64
    height: int = 64
    spp: int = 16
    name: str = "camera"

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward) unit vectors of the image plane, world space (computed once per
        camera placement; copies, so a caller may change them)."""
        return tuple(a.copy() for a in _camera_frame(tuple(self.origin), tuple(self.target), tuple(self.up)))


@functools.lru_cache(maxsize=256)
def _camera_frame(origin: tuple, target: tuple, up: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    forward = np.subtract(target, origin)
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    return right, np.cross(right, forward), forward


@dataclass(frozen=True)
class Shape:
    """Common fields of every shape: a name and its BRDF."""

    name: str
    bsdf: BRDF

    type: ClassVar[str] = "shape"

    def distance_to_surface(self, p: np.ndarray) -> float:
        """Distance (m) from a point to the surface (used to place probes)."""
        raise NotImplementedError

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        """Unit surface normal at a point on the surface (the side the shape faces)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Rectangle(Shape):
    """A rectangle: centre, unit normal (its front side), unit tangent ``u`` along ``size[0]``.

    Points are ``centre + a u + b v`` with |a| <= size[0]/2, |b| <= size[1]/2, v = normal x u.
    As an emitter it radiates from its front (normal) side only, like Mitsuba's area emitters.
    """

    centre: Vector = (0.0, 0.0, 0.0)
    normal: Vector = (0.0, 0.0, 1.0)
    tangent: Vector = (1.0, 0.0, 0.0)
    size: tuple[float, float] = (1.0, 1.0)

    type: ClassVar[str] = "rectangle"

    @property
    def bitangent(self) -> np.ndarray:
        """v = normal x u."""
        return np.cross(self.normal, self.tangent)

    def corners(self) -> np.ndarray:
        """(4, 3) corners, counter-clockwise seen from the front (so the polygon's normal is ``normal``)."""
        c, u, v = np.asarray(self.centre), np.asarray(self.tangent), self.bitangent
        hu, hv = self.size[0] / 2.0, self.size[1] / 2.0
        return np.array([c - hu * u - hv * v, c + hu * u - hv * v, c + hu * u + hv * v, c - hu * u + hv * v])

    def distance_to_surface(self, p: np.ndarray) -> float:
        d = np.subtract(p, self.centre)
        h = float(np.dot(d, self.normal))
        a = abs(float(np.dot(d, self.tangent))) - self.size[0] / 2
        b = abs(float(np.dot(d, self.bitangent))) - self.size[1] / 2
        return math.hypot(h, max(a, 0.0), max(b, 0.0))

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(self.normal)


@dataclass(frozen=True)
class Disk(Shape):
    """A disk: centre, unit normal (front side), radius (m)."""

    centre: Vector = (0.0, 0.0, 0.0)
    normal: Vector = (0.0, 0.0, 1.0)
    radius: float = 1.0

    type: ClassVar[str] = "disk"

    def distance_to_surface(self, p: np.ndarray) -> float:
        d = np.subtract(p, self.centre)
        h = float(np.dot(d, self.normal))
        r = float(np.linalg.norm(d - h * np.asarray(self.normal)))
        return math.hypot(h, max(r - self.radius, 0.0))

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(self.normal)


@dataclass(frozen=True)
class Sphere(Shape):
    """A sphere: centre, radius (m); its front side is the outside."""

    centre: Vector = (0.0, 0.0, 0.0)
    radius: float = 1.0

    type: ClassVar[str] = "sphere"

    def distance_to_surface(self, p: np.ndarray) -> float:
        return abs(float(np.linalg.norm(np.subtract(p, self.centre))) - self.radius)

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        d = np.subtract(p, self.centre)
        return d / np.linalg.norm(d)


@dataclass(frozen=True)
class Mesh(Shape):
    """A triangle mesh with a shading model.

    Attributes
    ----------
    mesh
        The triangles (with vertex normals).
    shading
        ``"flat"`` (one normal per face), ``"gouraud"`` (lighting evaluated per vertex, colours
        interpolated) or ``"phong"`` (normals interpolated, lighting per pixel).
    source
        The file it came from, or the generator call (for reports and hashing).
    """

    mesh: TriangleMesh | None = None
    shading: str = "phong"
    source: str = ""

    type: ClassVar[str] = "mesh"

    def distance_to_surface(self, p: np.ndarray) -> float:
        return math.inf  # probes on meshes name their shape explicitly

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        raise ValueError("probes on meshes are not supported")


@dataclass(frozen=True)
class AreaLight:
    """A uniform, one-sided Lambertian emitter of radiance Le (W/m^2/sr, RGB) on a named shape.

    Attributes
    ----------
    shape
        Name of the emitting shape (rectangle, disk or sphere); it emits from its front side.
    radiance
        Le, RGB.
    samples
        Gauss-Legendre points per axis of the light's parameter domain when the irradiance has no
        closed form (occluded, or a non-Lambertian receiver).
    """

    shape: str
    radiance: tuple[float, float, float]
    samples: int = 16

    kind: ClassVar[str] = "area"


@dataclass(frozen=True)
class Probe:
    """A named point measurement on a surface.

    Attributes
    ----------
    name
        Label.
    position
        World point on the surface of ``shape`` (m).
    view
        Unit direction from the point towards the viewer (for the outgoing radiance L).
    shape
        Name of the shape the point lies on.
    normal
        The surface normal there (front side).
    """

    name: str
    position: Vector
    view: Vector
    shape: str
    normal: Vector


Light = PointLight | DirectionalLight | SpotLight | AmbientLight | AreaLight

SPECTRAL_FIELDS = {
    PointLight: "intensity", SpotLight: "intensity", DirectionalLight: "irradiance", AreaLight: "radiance",
}
"""The colour field of each light type that may be a spectrum (ambient light and fog stay RGB)."""

LIGHT_COLOUR_FIELDS = SPECTRAL_FIELDS | {AmbientLight: "irradiance"}
"""The colour field of every light type."""


@dataclass(frozen=True)
class SpectralColour:
    """One colour of a spectral scene given as a spectrum.

    Attributes
    ----------
    owner
        ``"lights"`` or ``"shapes"``.
    index
        Position in ``Scene.lights`` or ``Scene.shapes``.
    attr
        The field: a light's ``intensity`` / ``irradiance`` / ``radiance``, a shape's BRDF ``kd`` / ``ks``.
    spectrum
        The spectrum (:class:`lightlab.physics.colour.Spectrum`): spectral intensity W/(sr nm), irradiance
        W/(m^2 nm) or radiance W/(m^2 sr nm) for lights; a reflectance in [0, 1] per wavelength for
        ``kd``, a specular scale for ``ks``.
    key
        Where it was given in the file (``"lights[0].intensity"``, ``"shapes[1].bsdf.kd"``).
    """

    owner: str
    index: int
    attr: str
    spectrum: "Spectrum"
    key: str

    @property
    def role(self) -> str:
        """``"emission"`` or ``"reflectance"``."""
        return "emission" if self.owner == "lights" else "reflectance"


@dataclass(frozen=True)
class Scene:
    """A validated scene file.

    Attributes
    ----------
    name, description
        From the file.
    checks
        The validations that apply (names from :data:`lightlab.scene.checks.CHECKS`).
    cameras
        Zero or more cameras (``[camera]`` or ``[[camera]]`` in the file).
    lights, shapes, probes
        As in the file, validated.
    fog
        ``None`` or a :class:`~lightlab.physics.fog.LinearFog` / :class:`~lightlab.physics.fog.ExponentialFog`.
    shadows
        Whether shapes cast shadows (default true).
    clamp
        The seed's optional clamping of the Phong model's result to [0, clamp] per channel.
    path
        The file it was loaded from.
    content_hash
        SHA-256 of the file and every mesh file and user BRDF source file it references (identifies
        references).
    cie171
        The CIE 171:2006 test case the scene reproduces (its ``[cie171] case``; the ids of
        :data:`lightlab.scene.checks.CIE171_CASES`), or None.
    """

    name: str
    description: str = ""
    checks: tuple[str, ...] = ()
    cameras: tuple[Camera, ...] = ()
    lights: tuple[Any, ...] = ()
    shapes: tuple[Shape, ...] = ()
    probes: tuple[Probe, ...] = ()
    fog: LinearFog | ExponentialFog | None = None
    shadows: bool = True
    clamp: float | None = None
    path: Path | None = None
    content_hash: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)
    spectra: tuple[SpectralColour, ...] = ()
    spectral_step: float = 5.0
    cie171: str | None = None

    @property
    def is_spectral(self) -> bool:
        """True when some colour is a spectrum: the scene is rendered per wavelength (lightlab) and in a
        spectral variant (Mitsuba); every other colour of such a scene is grey (a flat spectrum)."""
        return bool(self.spectra)

    def spectrum_of(self, owner: str, index: int, attr: str) -> "Spectrum | None":
        """The spectrum given for ``owner[index].attr`` (``"lights"``/``"shapes"``), or None (RGB/grey)."""
        for sc in self.spectra:
            if (sc.owner, sc.index, sc.attr) == (owner, index, attr):
                return sc.spectrum
        return None

    def at_wavelengths(self, wavelengths: tuple[float, float, float]) -> "Scene":
        """This scene as an RGB scene whose three channels are the wavelengths ``wavelengths`` (nm).

        Every spectral colour becomes its three values at those wavelengths; grey colours stay as they
        are (a flat spectrum has the same value everywhere). Rendering the result gives the spectral
        radiance at the three wavelengths: direct lighting is linear in each colour, channel by channel.
        """
        lights = list(self.lights)
        shapes = list(self.shapes)
        for sc in self.spectra:
            values = tuple(float(v) for v in sc.spectrum(np.asarray(wavelengths, dtype=float)))
            if sc.owner == "lights":
                lights[sc.index] = dataclasses.replace(lights[sc.index], **{sc.attr: values})
            else:
                shape = shapes[sc.index]
                shapes[sc.index] = dataclasses.replace(shape, bsdf=dataclasses.replace(shape.bsdf, **{sc.attr: values}))
        return dataclasses.replace(self, lights=tuple(lights), shapes=tuple(shapes), spectra=())

    def shape(self, name: str) -> Shape:
        """The shape called ``name``."""
        for s in self.shapes:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def area_lights(self) -> tuple[AreaLight, ...]:
        """The area lights."""
        return tuple(light for light in self.lights if isinstance(light, AreaLight))

    @property
    def ambient(self) -> AmbientLight | None:
        """The ambient light, if any (several are summed by the loader into one)."""
        for light in self.lights:
            if isinstance(light, AmbientLight):
                return light
        return None

    @property
    def delta_lights(self) -> tuple[Any, ...]:
        """Point, spot and directional lights."""
        return tuple(light for light in self.lights if isinstance(light, (PointLight, SpotLight, DirectionalLight)))
