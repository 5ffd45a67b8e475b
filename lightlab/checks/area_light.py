"""Placeholder while the check is written (replaced in this change)."""

from lightlab.checks.context import SceneRun
from lightlab.checks.record import CheckRecord

TRUTH = "not yet written"


def check_area_light(run: SceneRun) -> list[CheckRecord]:
    return [CheckRecord.not_evaluated("area_light", "not yet written")]
