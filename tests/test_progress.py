"""Progress off a terminal: plain lines on stderr, one when a phase ends and one per interval while
it runs (so a CI log shows life), nothing when disabled."""

from __future__ import annotations

import subprocess
import sys
import time

from lightlab.progress import progress_bar


def test_a_phase_ends_with_one_line(capsys):
    with progress_bar("scenes", 16) as update:
        update(16, 16)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("lightlab: scenes: 16/16 done, ") and err[0].endswith(" s")


def test_a_long_phase_writes_a_line_per_interval(capsys):
    with progress_bar("energy", 5, interval_s=0.05) as update:
        update(2, 5)
        time.sleep(0.32)  # about six intervals
        update(5, 5)
    err = capsys.readouterr().err.splitlines()
    assert 3 <= len(err) <= 9, err  # the intervals (timing on a loaded machine is loose) and the end
    assert err[0].startswith("lightlab: energy: 2/5 done") and err[-1].startswith("lightlab: energy: 5/5 done")


def test_disabled_writes_nothing_and_a_failed_phase_no_end_line(capsys):
    with progress_bar("colour", 1, enabled=False) as update:
        update(1, 1)
    try:
        with progress_bar("bench", 3):
            raise RuntimeError("planted")
    except RuntimeError:
        pass
    assert capsys.readouterr().err == ""


def test_a_real_process_piped_writes_lines_not_a_bar():
    code = ("from lightlab.progress import progress_bar\n"
            "with progress_bar('render', 2) as u:\n    u(2, 2)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout == ""
    assert res.stderr.startswith("lightlab: render: 2/2 done") and "\r" not in res.stderr
