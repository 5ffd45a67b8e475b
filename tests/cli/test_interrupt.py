"""The "nothing half-written" promise of ``lightlab report``: it builds the report in a temporary
folder beside ``--out`` and renames it into place, so an interrupted or failed run leaves the
previous report byte-identical and no temporary folder behind."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCENES = "cosine_law,inverse_square"  # probes only: the fastest scenes with Mitsuba comparisons


def _mitsuba_usable() -> bool:
    try:
        from lightlab.mitsuba_bridge.variants import probe_llvm, probe_mitsuba, usable_variants

        return bool(usable_variants(probe_mitsuba(), probe_llvm()))
    except Exception:  # noqa: BLE001
        return False


needs_mitsuba = pytest.mark.skipif(not _mitsuba_usable(), reason="no usable Mitsuba variant on this machine")


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lightlab", *args], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ), **kw)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def leftovers(parent: Path) -> list[Path]:
    return sorted(parent.glob(".latest.*.tmp"))


@pytest.fixture(scope="module")
def first_report(tmp_path_factory) -> Path:
    """A first, successful quick report into DIR/latest (probe scenes only: a few seconds)."""
    if not _mitsuba_usable():
        pytest.skip("no usable Mitsuba variant on this machine: 'lightlab report' cannot run")
    out = tmp_path_factory.mktemp("reports") / "latest"
    res = cli("report", "--quick", "--scenes", SCENES, "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert (out / "results.json").exists() and (out / "index.html").exists()
    return out


@pytest.fixture()
def report_dir(first_report, tmp_path) -> Path:
    """A private copy of the first report, so each test may damage its own."""
    out = tmp_path / "latest"
    shutil.copytree(first_report, out)
    return out


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@needs_mitsuba
@pytest.mark.parametrize("backend", [[], ["--workers", "2"], ["--scheduler", "local:2"]],
                         ids=["this process", "2 local processes", "Dask LocalCluster"])
def test_sigint_while_measuring_keeps_the_previous_report(report_dir, backend):
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group (the command and its worker
    processes). The command stops with 130, its workers are gone, the previous report is unchanged."""
    before = snapshot(report_dir)
    # a child started from a background job inherits SIGINT ignored (POSIX): give it the default, as a
    # terminal's Ctrl-C finds it; its own session, so that its process group is its own
    proc = subprocess.Popen([sys.executable, "-m", "lightlab", "report", "--quick", "--scenes", SCENES,
                             "--out", str(report_dir), *backend], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ), preexec_fn=_default_sigint, start_new_session=True)
    try:
        # wait until the run has made its temporary folder (it is measuring), then interrupt
        deadline = time.monotonic() + 20
        while not leftovers(report_dir.parent) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.poll() is not None:
            pytest.fail(f"the report finished before it could be interrupted: {proc.returncode}")
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        deadline = time.monotonic() + 20
        while _group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        workers_left = _group_alive(proc.pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
    assert not workers_left, "worker processes outlived the interrupted run"
    assert proc.returncode != 0, (out, err)
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert err.strip().splitlines()[-1] == "lightlab: interrupted", err[-2000:]
    assert snapshot(report_dir) == before, "the previous report changed"
    assert leftovers(report_dir.parent) == [], "a temporary report folder was left behind"
    assert not (report_dir.parent / "previous").exists()


def test_unwritable_parent_keeps_the_previous_report(report_dir):
    """A folder nothing can be written into, even as root: chattr +i (immutable)."""
    parent = report_dir.parent
    chattr = shutil.which("chattr")
    if chattr is None:
        pytest.skip("chattr is not available: cannot make a folder unwritable for root")
    before = snapshot(report_dir)
    src = report_dir / "results.json"
    copy = parent.parent / f"{parent.name}-results.json"  # --from outside the immutable folder
    shutil.copy(src, copy)
    res = subprocess.run([chattr, "+i", str(parent)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"chattr +i is not permitted here ({res.stderr.strip() or res.returncode})")
    try:
        res = cli("report", "--from", str(copy), "--out", str(report_dir))
    finally:
        subprocess.run([chattr, "-i", str(parent)], check=True)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.splitlines()) == 1, res.stderr
    assert res.stderr.startswith("lightlab: error: ") and "cannot write" in res.stderr
    assert snapshot(report_dir) == before
    assert leftovers(parent) == []


def test_out_below_a_file_is_one_line(report_dir, tmp_path):
    """Writing fails another way (root ignores permission bits): --out inside a path whose parent
    is a file."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    res = cli("report", "--from", str(report_dir / "results.json"), "--out", str(blocker / "latest"))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.splitlines()) == 1, res.stderr
    assert res.stderr.startswith("lightlab: error: ")
    assert blocker.read_text() == "not a folder"


def test_out_is_a_file_is_one_line(report_dir, tmp_path):
    target = tmp_path / "latest-file"
    target.write_text("keep me")
    res = cli("report", "--from", str(report_dir / "results.json"), "--out", str(target))
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1 and "Traceback" not in res.stderr, res.stderr
    assert target.read_text() == "keep me"


def test_full_disk():
    pytest.skip("a full disk needs a tiny filesystem (tmpfs / loop mount), which needs mount privileges this "
                "test suite does not assume; the publish path's OSError handling is covered by the "
                "unwritable-folder test")
