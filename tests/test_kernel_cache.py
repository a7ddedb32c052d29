"""The kernel cache cannot lie: a library is found by the C text it was compiled from and the
toolchain that compiled it, loaded only when its bytes match the record beside it (else
rebuilt, in a fresh process that would die of a bad one), and where nothing can be written the
law is built in a temporary directory, then run on CasADi's virtual machine, one warning line
each.

Most cases compile a two-output probe (a few ms of C), checked against the same formula in
numpy; the edit-after-import case compiles the kinematic law twice, each in its own process."""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gcs_hybrid.control import kernel_cache
from gcs_hybrid.control.kernel import NG, NX, NY, X, load_kernel
from gcs_hybrid.control.kernel_cache import (
    FLAGS,
    Record,
    Toolchain,
    cache_key,
    compiled_library,
)
from gcs_hybrid.rotations import random_rotation

ROOT = Path(__file__).resolve().parent.parent
PROBE_X = (0.3, -1.2)
#: The probe's entry point: one evaluation of ``probe`` on a 2-vector.
PROBE_ENTRY = """
int probe_eval(const casadi_real* x, casadi_real* y) {{
  const casadi_real* arg[1]; casadi_real* res[1];
  casadi_int iw[{iw} + 1]; casadi_real w[{w} + 1];
  arg[0] = x; res[0] = y;
  return probe(arg, res, iw, w, 0);
}}
"""


def probe_library(cache: Path | None = None, **kwargs) -> ctypes.CDLL | None:
    """The probe y = (sin(x0) x1, x0^2 + exp(x1)) through :func:`compiled_library`."""
    x = ca.SX.sym("x", 2)
    f = ca.Function("probe", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[0] ** 2 + ca.exp(x[1]))])
    return compiled_library("probe", [f], PROBE_ENTRY.format(iw=f.sz_iw(), w=f.sz_w()),
                            cache=cache, **kwargs)


def probe_values(lib: ctypes.CDLL) -> list[float]:
    x, y = (ctypes.c_double * 2)(*PROBE_X), (ctypes.c_double * 2)()
    assert lib.probe_eval(x, y) == 0
    return list(y)


def expected_probe_values() -> list[float]:
    x0, x1 = PROBE_X
    return [np.sin(x0) * x1, x0**2 + np.exp(x1)]


def _entries(directory: Path) -> list[Path]:
    return sorted(directory.glob("probe-*.so"))


def _verified(lib: Path) -> bool:
    record = Record.read(lib.with_suffix(".json"))
    return Record.of(record.key, lib.read_bytes()) == record


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache directory holding the probe's entry, compiled once for the module."""
    cache = tmp_path_factory.mktemp("built")
    assert probe_library(cache) is not None
    return cache


@pytest.fixture
def cache(built: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The default cache directory under a fresh $XDG_CACHE_HOME, holding a copy of the
    probe's entry."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    directory = kernel_cache.cache_dir()
    shutil.copytree(built, directory)
    return directory


def test_the_key_is_the_c_text_the_compiler_its_version_the_flags_and_the_machine():
    tc = Toolchain("/usr/bin/gcc-12", "gcc (Debian 12.2.0-14) 12.2.0", FLAGS, "x86_64")
    keys = {cache_key("int a;", tc), cache_key("int a; ", tc),
            cache_key("int a;", replace(tc, compiler="/usr/bin/clang")),
            cache_key("int a;", replace(tc, version="gcc (Debian 12.2.0-15) 12.2.0")),
            cache_key("int a;", replace(tc, flags=(*FLAGS, "-ffast-math"))),
            cache_key("int a;", replace(tc, machine="aarch64"))}
    assert len(keys) == 6
    assert cache_key("int a;", tc) == cache_key("int a;", replace(tc))


def test_the_toolchain_is_the_resolved_compiler_its_version_line_and_this_machine(tmp_path,
                                                                                  monkeypatch):
    real = tmp_path / "fakecc-9"
    real.write_text('#!/bin/sh\necho "fakecc 9.1 (test)"\necho "second line"\n')
    real.chmod(0o755)
    (tmp_path / "fakecc").symlink_to(real)
    monkeypatch.setenv("CC", str(tmp_path / "fakecc"))
    monkeypatch.setattr(kernel_cache.platform, "machine", lambda: "riscv64")
    assert Toolchain.find(("-O1",)) == Toolchain(str(real), "fakecc 9.1 (test)", ("-O1",),
                                                 "riscv64")


@pytest.mark.parametrize("change", ["compiler", "flags", "machine"])
def test_a_library_cached_by_another_toolchain_is_not_loaded(change, cache, tmp_path,
                                                             monkeypatch, capsys):
    kwargs = {}
    if change == "compiler":
        wrapper = tmp_path / "other-cc"
        wrapper.write_text(f'#!/bin/sh\nexec {Toolchain.find().compiler} "$@"\n')
        wrapper.chmod(0o755)
        monkeypatch.setenv("CC", str(wrapper))
    elif change == "flags":
        kwargs["flags"] = ("-O1", *FLAGS)
    else:
        monkeypatch.setattr(kernel_cache.platform, "machine", lambda: "not-this-machine")
    (before,) = _entries(cache)
    lib = probe_library(**kwargs)
    assert np.allclose(probe_values(lib), expected_probe_values(), rtol=1e-15, atol=0)
    assert before in _entries(cache) and len(_entries(cache)) == 2
    assert all(_verified(e) for e in _entries(cache))
    assert capsys.readouterr().err == ""


def test_a_verified_library_is_loaded_not_rebuilt(cache, capsys):
    (entry,) = _entries(cache)
    before = entry.stat()
    lib = probe_library()
    assert np.allclose(probe_values(lib), expected_probe_values(), rtol=1e-15, atol=0)
    after = entry.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert _entries(cache) == [entry] and capsys.readouterr().err == ""


def _damage(entry: Path, how: str) -> str:
    """Damage the entry ``how``; the reason its warning must give."""
    data = entry.read_bytes()
    if how == "truncated":
        entry.write_bytes(data[: len(data) // 2])
        return f"({len(data) // 2} bytes, {len(data)} expected)"
    if how == "garbage":
        entry.write_bytes(np.random.default_rng(5).bytes(len(data)))
    elif how == "one byte changed":
        entry.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    else:
        entry.with_suffix(".json").unlink()
        return "No such file or directory"
    return "(its key or SHA-256 differs from its record)"


@pytest.mark.parametrize("how", ["truncated", "garbage", "one byte changed", "without its record"])
def test_a_damaged_library_is_rebuilt_by_a_fresh_process_not_loaded(how, cache):
    """In its own process: loading a truncated library dies of SIGBUS, a garbage one raises."""
    (entry,) = _entries(cache)
    reason = _damage(entry, how)
    done = subprocess.run(
        [sys.executable, "-c", "import json; from tests.test_kernel_cache import probe_library, "
         "probe_values; print(json.dumps(probe_values(probe_library())))"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert np.allclose(json.loads(done.stdout), expected_probe_values(), rtol=1e-15, atol=0)
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"gcs-hybrid: warning: the cached {entry} is damaged (")
    assert reason in line and line.endswith("): rebuilding it")
    assert _entries(cache) == [entry] and _verified(entry)


def _unwritable(directory: Path, how: str) -> None:
    if how == "a file where the directory is":
        directory.parent.mkdir(parents=True, exist_ok=True)
        directory.write_text("not a directory")
    else:
        directory.mkdir(parents=True)
        directory.chmod(stat.S_IRUSR | stat.S_IXUSR)


@pytest.mark.parametrize("how", [
    "a file where the directory is",
    pytest.param("read-only", marks=pytest.mark.skipif(
        os.geteuid() == 0, reason="root writes into a read-only directory"))])
def test_an_unwritable_cache_builds_in_a_temporary_directory_after_one_warning(
        how, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    _unwritable(kernel_cache.cache_dir(), how)
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    lib = probe_library()
    assert np.allclose(probe_values(lib), expected_probe_values(), rtol=1e-15, atol=0)
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"gcs-hybrid: warning: the kernel cache {kernel_cache.cache_dir()} "
                           f"cannot be used (")
    assert line.endswith("probe is built in a temporary directory for this process")
    assert list((tmp_path / "tmp").iterdir()) == []


def test_with_nowhere_to_compile_the_law_runs_on_the_virtual_machine_with_the_same_numbers(
        tmp_path, monkeypatch, capsys):
    compiled = load_kernel("kinematic")
    capsys.readouterr()
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    _unwritable(kernel_cache.cache_dir(), "a file where the directory is")
    (tmp_path / "not-a-directory").write_text("")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "not-a-directory"))
    vm = load_kernel.__wrapped__("kinematic")
    assert compiled.compiled and not vm.compiled
    cache_line, vm_line = capsys.readouterr().err.splitlines()
    assert "temporary directory" in cache_line
    assert vm_line.startswith("gcs-hybrid: warning: no temporary directory can be used either")
    assert vm_line.endswith("runs on CasADi's virtual machine (same numbers, slower)")
    rng = np.random.default_rng(2)
    x, g = rng.normal(size=(4, NX)), np.abs(rng.normal(size=NG)) + 0.5
    for row in x:
        row[X["R"]], row[X["R_d"]] = random_rotation(rng).ravel(), random_rotation(rng).ravel()
        row[X["q1"]] /= np.linalg.norm(row[X["q1"]])
    ours, theirs = np.empty((4, NY)), np.empty((4, NY))
    vm.flow(x, g, ours)
    compiled.flow(x, g, theirs)
    assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-12)


#: Run in a copy of the package: import the law, optionally edit flow_map.py on disk (the
#: thrust doubled), then build the kinematic kernel and evaluate it, compiled and on the VM.
EDIT_AFTER_IMPORT = '''
import json, sys
from pathlib import Path
import numpy as np
from gcs_hybrid.control import kernel as k
if sys.argv[1] == "edit":
    path = Path(k.fm.__file__)
    path.write_text(path.read_text() + """

_thrust_before_the_edit = thrust


def thrust(o, g, kin):
    return 2.0 * _thrust_before_the_edit(o, g, kin)
""")
rng = np.random.default_rng(1)
x, g = rng.normal(size=k.NX), np.abs(rng.normal(size=k.NG)) + 0.5
x[k.X["R"]] = x[k.X["R_d"]] = np.eye(3).ravel()
x[k.X["q1"]], x[k.X["h"]] = [1.0, 0.0, 0.0, 0.0], 1.0
y = np.empty(k.NY)
k.load_kernel("kinematic").flow(x, g, y)
flow = k.build_functions("kinematic", "atan")[1]
print(json.dumps({"compiled": y.tolist(), "vm": np.asarray(flow(x, g)).ravel().tolist()}))
'''


def test_a_process_that_imported_the_law_then_saw_it_edited_never_caches_the_old_law_as_new(
        tmp_path):
    """The first process builds after flow_map.py changed under it: it runs (and caches) the
    law it imported; the next process, importing the edited law, must run the edited one."""
    copy = tmp_path / "src"
    shutil.copytree(ROOT / "gcs_hybrid", copy / "gcs_hybrid",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(copy), XDG_CACHE_HOME=str(tmp_path / "xdg"),
               PYTHONDONTWRITEBYTECODE="1")

    def run(mode: str) -> dict[str, list[float]]:
        done = subprocess.run([sys.executable, "-c", EDIT_AFTER_IMPORT, mode], cwd=copy, env=env,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and done.stderr == "", done.stderr
        return json.loads(done.stdout)

    first, second = run("edit"), run("after")
    assert second["vm"][0] == pytest.approx(2.0 * first["vm"][0], rel=1e-12)  # the edit took
    assert np.allclose(first["compiled"], first["vm"], rtol=1e-12, atol=1e-12)
    assert np.allclose(second["compiled"], second["vm"], rtol=1e-12, atol=1e-12)
