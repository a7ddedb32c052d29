"""An ``--out`` that cannot be a run directory is bad input: one line on stderr naming it and
why, exit status 2, no traceback, nothing started: a file, a path under a file, a directory the
command may not write into, a new one whose parent it may not create."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys

import pytest

from gcs_hybrid.cli import main

SCENARIO = "config/scenarios/sitl_paper.yaml"
GCS = [sys.executable, "-m", "gcs_hybrid.cli"]
#: prctl(2)'s PR_CAPBSET_DROP, and the capabilities by which root writes into any directory
#: whatever its mode: CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH (linux/capability.h).
PR_CAPBSET_DROP = 24
ROOTS_OVERRIDES = (1, 2)
_LIBC = ctypes.CDLL(None, use_errno=True)


def _without_overrides() -> None:
    """In the child, before it runs: no capability to override a file's mode (root's), so that
    it meets a mode-555 directory as any user does."""
    for cap in ROOTS_OVERRIDES:
        if _LIBC.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")

@pytest.mark.parametrize("command", [["sitl", SCENARIO], ["sim", SCENARIO]])
@pytest.mark.parametrize(("out", "why"), [
    ("f", "cannot be the run directory: it is a file"),
    ("f/run", "cannot be the run directory: {d}/f is a file"),
])
def test_an_out_that_is_or_is_under_a_file_is_one_line(tmp_path, capsys, command, out,
                                                       why) -> None:
    (tmp_path / "f").write_text("keep me")
    assert main([*command, "--out", str(tmp_path / out)]) == 2
    assert capsys.readouterr().err == (f"gcs-hybrid: --out {tmp_path / out}: "
                                       f"{why.format(d=tmp_path)}\n")
    assert (tmp_path / "f").read_text() == "keep me"


@pytest.mark.parametrize(("out", "why"), [
    ("", "cannot be the run directory: not writable (Permission denied)"),
    ("new/run", "cannot be the run directory: Permission denied: {ro}/new"),
])
def test_an_out_that_cannot_be_written_or_made_is_one_line(tmp_path, out, why) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    target = ro / out if out else ro
    done = subprocess.run([*GCS, "sitl", SCENARIO, "--out", str(target)], capture_output=True,
                          text=True, timeout=60,
                          preexec_fn=_without_overrides if os.geteuid() == 0 else None)
    ro.chmod(0o755)
    assert done.returncode == 2, done.stderr
    assert done.stderr == f"gcs-hybrid: --out {target}: {why.format(ro=ro)}\n"
    assert done.stdout == "" and not any(ro.iterdir())
