"""
The checks registry
===================

One table, :data:`REGISTRY`, maps each check name a scene may declare to the function that
evaluates it, what it needs in the scene (:data:`lightlab.scene.checks.CHECKS`, which the loader
enforces) and where its truth comes from. :func:`evaluate` runs a scene's declared checks: every
declared check produces at least one record, and a check that raises gives an ``error`` record
with its message instead of disappearing.

A name the loader accepts always has a function here: importing this module fails otherwise
(and ``tests/checks/test_registry.py`` says so).

- :class:`CheckSpec`, :data:`REGISTRY`, :func:`evaluate`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from lightlab.checks import ambient, area_light, fog, highlights, images, probes, radiance_invariance, shading
from lightlab.checks.cie171 import check as cie171
from lightlab.checks.energy import check as energy
from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord
from lightlab.errors import LightlabError
from lightlab.mitsuba_bridge.translate import Untranslatable
from lightlab.scene.checks import CHECKS, Check

__all__ = ["CheckSpec", "REGISTRY", "evaluate"]


@dataclass(frozen=True)
class CheckSpec:
    """A check: its name, its function, its truth and its needs."""

    name: str
    evaluate: Callable[[SceneRun], list[CheckRecord]]
    truth: str
    """Where the expected values come from."""

    @property
    def needs(self) -> Check:
        """What the scene must contain (enforced by the loader)."""
        return CHECKS[self.name]

    @property
    def description(self) -> str:
        """What the check verifies."""
        return CHECKS[self.name].description


REGISTRY: dict[str, CheckSpec] = {spec.name: spec for spec in (
    CheckSpec("inverse_square", probes.check_inverse_square,
              "I cos(theta) / d^2 at each probe, written in the check; the fitted slope of log E against log d is -2"),
    CheckSpec("cosine_law", probes.check_cosine_law,
              "E_perp cos(theta) (directional) and I cos(theta) / d^2 (point) at each probe, written in the check"),
    CheckSpec("attenuation", probes.check_attenuation,
              "I cos(theta) / (kc + kl d + kq d^2) at each probe, written in the check"),
    CheckSpec("falloff", probes.check_falloff,
              "the spot's profile (cos^m, or Mitsuba's linear-in-angle ramp) times I cos(theta) / d^2, written in "
              "the check"),
    CheckSpec("probes", probes.check_probes_against_mitsuba,
              "Mitsuba's radiancemeters (the cached reference), z-tested or to a relative tolerance"),
    CheckSpec("area_light", area_light.check_area_light, area_light.TRUTH),
    CheckSpec("images", images.check_images,
              "Mitsuba's reference image (mean and per-sample variance); z-tests per pixel and over the image"),
    CheckSpec("radiance_invariance", radiance_invariance.check_radiance_invariance,
              "L = kd E / pi of the plane seen by every camera, written in the check (radiance does not depend on "
              "distance); the cameras' images must agree"),
    CheckSpec("fog", fog.check_fog,
              "fog blending over the distance along each view ray to the plane, intersected in the check"),
    CheckSpec("shading", shading.check_shading,
              "the analytic sphere each mesh tessellates, shaded in the check (ray-sphere hits, exact normals)"),
    CheckSpec("ambient", ambient.check_ambient, "kd E_amb / pi on every front-facing pixel, written in the check"),
    CheckSpec("energy", energy.check_energy,
              "the directional albedo's maximum over incidence (<= 1 conserves), and the closed-form albedo at "
              "normal incidence where one exists (Giesen 2009; Lafortune & Willems 1994)"),
    CheckSpec("highlights", highlights.check_highlights, highlights.TRUTH),
    CheckSpec("cie171", cie171.check_cie171, cie171.TRUTH),
)}
"""Every check a scene may declare, by name."""

_missing = set(CHECKS) ^ set(REGISTRY)
if _missing:  # a declared check without a function (or a function no scene may declare) is a bug
    raise ImportError(f"checks without both a name in lightlab.scene.checks.CHECKS and a function in the registry: "
                      f"{sorted(_missing)}")


def evaluate(run: SceneRun, names: tuple[str, ...] | None = None) -> list[CheckRecord]:
    """Every declared check of ``run.scene`` (or those named), at least one record each.

    A check that raises gives an ``error`` record with its message; one whose scene has no Mitsuba
    counterpart for a Mitsuba record, or no usable Mitsuba, gives ``not_evaluated`` records (the
    check functions decide); a check that returns nothing is a bug and gives an ``error`` record.
    """
    out: list[CheckRecord] = []
    for name in names if names is not None else run.scene.checks:
        spec = REGISTRY[name]
        try:
            records = list(spec.evaluate(run))
        except Untranslatable as exc:
            records = [CheckRecord.not_evaluated(name, f"no Mitsuba counterpart: {exc}", renderer="mitsuba")]
        except (LightlabError, ArithmeticError, ValueError, KeyError, IndexError, TypeError, RuntimeError,
                OSError) as exc:
            records = [CheckRecord.error(name, f"{type(exc).__name__}: {exc}")]
        if not records:
            records = [CheckRecord.error(name, "the check produced no record (a bug in lightlab)")]
        for r in records:
            if r.name != name:
                raise AssertionError(f"check {name!r} returned a record named {r.name!r}")
        out += [r if r.truth else _with_truth(r, spec.truth) for r in records]
    return out


def _with_truth(r: CheckRecord, truth: str) -> CheckRecord:
    return replace(r, truth=truth)
