"""
The summary
===========

One summary of a run's records, computed once (:func:`summarise`) and read by results.json, the
CLI's last line, the page's banner and the exit status. The verdict is ``pass`` only when every
record was evaluated and passed: a ``not_evaluated`` or ``error`` record fails the run.

- :func:`summarise`.
"""

from __future__ import annotations

__all__ = ["summarise", "exit_status", "summary_line"]


def summarise(scenes: list[dict], colour_checks: list[dict] | None = None) -> dict:
    """The ``summary``: counts over every scene's check records and the colour checks
    (``colour.checks``) by status. A check a scene declares (``declared_checks``) with no record
    of that name counts as not evaluated. The verdict is ``"pass"`` only when every check was
    evaluated and passed (and there is at least one: nothing evaluated is no pass). A record without ``status`` (the older form) counts by ``passed``.

    Examples
    --------
    >>> s = summarise([{"declared_checks": ["a", "b"], "analytic_only": None,
    ...                 "checks": [{"name": "a", "status": "pass"}, {"name": "a", "status": "fail"}]}])
    >>> s["checks"], s["passed"], s["failed"], s["not_evaluated"], s["verdict"]
    (3, 1, 1, 1, 'fail')
    >>> summarise([], [{"name": "x", "status": "pass", "passed": True}])["verdict"]
    'pass'
    """
    counts = {"pass": 0, "fail": 0, "not_evaluated": 0, "error": 0}
    records = [c for s in scenes for c in s.get("checks") or []] + list(colour_checks or [])
    for c in records:
        status = c.get("status") or ("pass" if c.get("passed") else "fail")
        counts[status if status in counts else "error"] += 1
    for s in scenes:
        named = {c.get("name") for c in s.get("checks") or []}
        counts["not_evaluated"] += sum(1 for d in s.get("declared_checks") or [] if d not in named)
    total = sum(counts.values())
    return {"checks": total, "passed": counts["pass"], "failed": counts["fail"],
            "not_evaluated": counts["not_evaluated"], "error": counts["error"],
            "verdict": "pass" if total and counts["pass"] == total else "fail", "scenes": len(scenes),
            "analytic_only": sum(1 for s in scenes if s.get("analytic_only"))}


def exit_status(summary: dict) -> int:
    """0 when the verdict is pass, else 1.

    >>> exit_status({"verdict": "pass"}), exit_status({"verdict": "fail"})
    (0, 1)
    """
    return 0 if summary.get("verdict") == "pass" else 1


def summary_line(summary: dict) -> str:
    """The verdict in one line (the CLI's last line).

    >>> summary_line({"verdict": "fail", "checks": 5, "passed": 3, "failed": 1, "not_evaluated": 1, "error": 0,
    ...               "scenes": 2, "analytic_only": 0})
    'FAIL: 3 of 5 checks passed, 1 failed, 1 not evaluated, 0 errors (2 scenes, 0 analytic only)'
    """
    head = "PASS" if summary.get("verdict") == "pass" else "FAIL"
    return (f"{head}: {summary.get('passed', 0)} of {summary.get('checks', 0)} checks passed, "
            f"{summary.get('failed', 0)} failed, {summary.get('not_evaluated', 0)} not evaluated, "
            f"{summary.get('error', 0)} errors ({summary.get('scenes', 0)} scene{'' if summary.get('scenes', 0) == 1 else 's'}, "
            f"{summary.get('analytic_only', 0)} analytic only)")
