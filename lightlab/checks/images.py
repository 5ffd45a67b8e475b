"""
The images check
================

Each camera's lightlab image against Mitsuba's reference of the same scene
(:func:`lightlab.checks.compare.compare_image`): the per-pixel z-test of Mitsuba's own render tests and
the aggregate tests over the image, with the reference's per-sample variance.

- :func:`check_images`.
"""

from __future__ import annotations

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord

__all__ = ["check_images"]


def check_images(run: SceneRun) -> list[CheckRecord]:
    """One record per camera: rejected pixel-channels against what the test allows, and the
    aggregate tests' verdicts (the image passes only when every test passes)."""
    if not run.with_mitsuba:
        return [CheckRecord.not_evaluated("images", run.mitsuba_reason, renderer="lightlab vs mitsuba")]
    out = []
    for cam in run.scene.cameras:
        cmp = run.comparison(cam)
        ref = run.reference(cam)
        failing = [t.name for t in getattr(cmp, "tests", ()) if not t.passed]
        detail = (f"rel L2 {cmp.rel_l2:.2e}, max z {cmp.max_z:.1f}, {cmp.spp} spp reference ({ref.status})"
                  + (f"; fails: {', '.join(failing)}" if failing else ""))
        out.append(CheckRecord.judge("images", float(cmp.rejected), float(cmp.allowed), passed=cmp.passed,
                                     metric=f"[{cam.name}] rejected pixel-channels (z-test)", unit="count",
                                     renderer="lightlab vs mitsuba", detail=detail,
                                     data={"camera": cam.name} | cmp.to_dict()))
    return out
