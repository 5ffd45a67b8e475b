"""lightlab.interrupt (tests/cli/test_interrupt.py: the report's interruption end to end): an interrupt whose exception some code swallowed still stops the run at the
next phase boundary (in a child process: the test sends itself SIGINT)."""

from __future__ import annotations

import signal
import subprocess
import sys

SWALLOWED = """
import os, signal, time
from lightlab import interrupt
from lightlab.progress import progress_bar
interrupt.install()
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.5)
except Exception as exc:  # noqa
    raise SystemExit("KeyboardInterrupt is not an Exception")
except BaseException:
    pass  # what a caller that tolerates a failing Mitsuba call does to an interrupt converted into an error
print("swallowed", interrupt.interrupted(), flush=True)
try:
    with progress_bar("next phase", 1, enabled=False):
        print("the next phase ran", flush=True)
except KeyboardInterrupt:
    print("stopped before the next phase", flush=True)
"""


def _default_sigint() -> None:
    """A child started from a background job inherits SIGINT ignored (POSIX); a terminal's Ctrl-C
    finds the default disposition, which Python turns into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_a_swallowed_interrupt_stops_the_next_phase():
    res = subprocess.run([sys.executable, "-c", SWALLOWED], capture_output=True, text=True, timeout=60,
                         preexec_fn=_default_sigint)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == ["swallowed True", "stopped before the next phase"]


def test_without_an_interrupt_phases_run():
    res = subprocess.run([sys.executable, "-c", "from lightlab import interrupt\nfrom lightlab.progress import progress_bar\n"
                          "interrupt.install()\nwith progress_bar('p', 1, enabled=False):\n    print('ran')"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "ran", res.stderr
