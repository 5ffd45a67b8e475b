"""
The summary
===========

One summary of a run's records, computed once (:func:`summarise`) and read by results.json, the
CLI's last line, the page's banner and the exit status. The verdict is ``pass`` only when every
record was evaluated and passed: a ``not_evaluated`` or ``error`` record fails the run.

- :func:`summarise`.
"""

from __future__ import annotations

__all__ = ["summarise", "exit_status"]


def summarise(scenes: list[dict], colour_checks: list[dict] | None = None) -> dict:
    """Counts of the records by status, over every scene's checks and the published colour values.

    Examples
    --------
    >>> s = summarise([{"checks": [{"status": "pass"}, {"status": "not_evaluated"}], "analytic_only": None}])
    >>> s["passed"], s["not_evaluated"], s["verdict"]
    (1, 1, 'fail')
    >>> summarise([{"checks": [{"status": "pass"}], "analytic_only": None}])["verdict"]
    'pass'
    >>> summarise([{"checks": [], "analytic_only": None}])["verdict"]   # nothing evaluated: no pass
    'fail'
    """
    records = [c for s in scenes for c in s.get("checks", [])] + list(colour_checks or [])
    count = {k: sum(1 for c in records if c.get("status") == k) for k in ("pass", "fail", "not_evaluated", "error")}
    return {"checks": len(records), "passed": count["pass"], "failed": count["fail"],
            "not_evaluated": count["not_evaluated"], "error": count["error"],
            "verdict": "pass" if records and count["pass"] == len(records) else "fail",
            "scenes": len(scenes), "analytic_only": sum(1 for s in scenes if s.get("analytic_only"))}


def exit_status(summary: dict) -> int:
    """0 when the verdict is pass, else 1.

    >>> exit_status({"verdict": "pass"}), exit_status({"verdict": "fail"})
    (0, 1)
    """
    return 0 if summary.get("verdict") == "pass" else 1
