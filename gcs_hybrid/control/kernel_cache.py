"""CasADi functions compiled to a shared library, cached on disk under a key that cannot lie.

:func:`compiled_library` takes any list of CasADi functions (and extra C to compile with them,
such as batched entry points), generates their C source and returns the loaded library
(``ctypes.CDLL``), or None when it cannot be compiled here: the caller then evaluates the same
functions on CasADi's virtual machine (same numbers, slower).

**The key** is the SHA-256 of the C source text itself (exactly what the compiler reads), the
compiler (its resolved path and the first line of its ``--version``), the flags and the CPU
architecture (``platform.machine()``). Nothing else goes into the library: the Python and CasADi
versions only matter through the text they generate, which is in the key. So a cached library
is always the compilation of the source its caller generated in this process, whatever the
files on disk say now.

The price is generating the source at every start, which needs CasADi. Measured for the
control law's full level on this project's 2-core machine: import casadi 15-22 ms, trace the
law 12-21 ms, generate the C 10-20 ms, against 0.5 ms to load a cached library. A key from the
law's Python source was rejected as not honest: ``inspect.getsource`` reads the file on disk
when first asked (not the text that was imported), the bytecode that runs may come from a
``.pyc`` that Python judged fresh by an mtime in whole seconds and a size, and CasADi itself
shapes the code. About 50 ms per library (a fresh process's first full-level evaluation: median
0.33 s, was 0.28 s) is the cost of a key that is the compiled text.

**An entry** is ``<name>-<key>.so`` with ``<name>-<key>.json`` beside it (the full key, the
library's size and SHA-256). A library is loaded only when its bytes match its record; a
truncated, garbage or unrecorded one (a crash, a full disk, a hand edit) is rebuilt, with one
warning line. Builders compile in a private temporary directory inside the cache, load their
own output from there, and publish it by ``os.replace`` (the library, then its record, each
synced first), so concurrent builders never see each other's half-written files, and a file at
an entry's path is only ever replaced by a complete build of the same key. (With a compiler
whose output varies from run to run, two racing builders can leave one's record beside the
other's library: the next start finds them apart and rebuilds; it never loads the mismatch.)

**Where it is built**: in the cache directory (``$XDG_CACHE_HOME`` or ``~/.cache``, then
``gcs-hybrid/kernels``); if that cannot be written or loaded from (read-only, a file where the
directory should be, mounted noexec), in a temporary directory for this process (deleted once
loaded), with one warning line; if that fails too, or there is no C compiler at all, None with
one warning line (the virtual machine). A compiler that exists but fails on the source is not a
place problem: :class:`~gcs_hybrid.errors.KernelBuildError` names it and its first line of
error, since a broken toolchain is the operator's to fix, not to fly around.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from gcs_hybrid.errors import KernelBuildError

#: The compiler's flags, after the source file (so that -lm follows it).
FLAGS = ("-O2", "-fPIC", "-shared", "-lm")
#: The layout of an entry and its record; a new layout is a new key.
FORMAT = 1

Warn = Callable[[str], None]  #: reports one line


def warn_line(text: str) -> None:
    """The default report: one line on stderr, as the command lines report."""
    print(f"gcs-hybrid: warning: {text}", file=sys.stderr, flush=True)


def cache_dir() -> Path:
    """Where compiled libraries are kept: $XDG_CACHE_HOME (or ~/.cache)/gcs-hybrid/kernels."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gcs-hybrid" / "kernels"


def find_compiler() -> str | None:
    """The C compiler: $CC if it names one, else cc or gcc; None if there is none."""
    cc = os.environ.get("CC")
    return (shutil.which(cc) if cc else None) or shutil.which("cc") or shutil.which("gcc")


@dataclass(frozen=True)
class Toolchain:
    """How a library is compiled: ``compiler`` (resolved path), the first line of its
    ``--version``, its ``flags`` and the CPU architecture it compiles for."""

    compiler: str
    version: str
    flags: tuple[str, ...]
    machine: str

    @classmethod
    def find(cls, flags: Sequence[str] = FLAGS) -> Toolchain | None:
        """The toolchain of :func:`find_compiler` on this machine; None without a compiler."""
        cc = find_compiler()
        if cc is None:
            return None
        cc = os.path.realpath(cc)
        proc = _run([cc, "--version"], None)
        version = ((proc.stdout or proc.stderr).strip().splitlines() or [""])[0]
        return cls(cc, version, tuple(flags), platform.machine())


def generate_c(name: str, functions: Sequence[Any], extra_c: str = "") -> str:
    """The C source of CasADi ``functions`` (double precision, no header), then ``extra_c``."""
    import casadi as ca

    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    for f in functions:
        gen.add(f)
    return gen.dump() + extra_c


def cache_key(source: str, toolchain: Toolchain) -> str:
    """The key of the library compiled from ``source`` with ``toolchain`` (SHA-256, hex)."""
    text = json.dumps({"format": FORMAT, "source": source, **asdict(toolchain)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Record:
    """What is stored beside a library: its ``key``, ``size`` [bytes] and ``sha256`` (hex)."""

    key: str
    size: int
    sha256: str

    @classmethod
    def of(cls, key: str, data: bytes) -> Record:
        return cls(key, len(data), hashlib.sha256(data).hexdigest())

    @classmethod
    def read(cls, path: Path) -> Record:
        """The record in ``path``; ValueError if it is not one."""
        try:
            return cls(**json.loads(path.read_text()))
        except (TypeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path.name} is not a record") from exc

    def mismatch(self, found: Record) -> str | None:
        """Why a library described by ``found`` is not this one; None if it is."""
        if found == self:
            return None
        if found.size != self.size:
            return f"{found.size} bytes, {self.size} expected"
        return "its key or SHA-256 differs from its record"


def compiled_library(name: str, functions: Sequence[Any], extra_c: str = "", *,
                     flags: Sequence[str] = FLAGS, cache: Path | None = None,
                     warn: Warn = warn_line) -> ctypes.CDLL | None:
    """The CasADi ``functions`` and ``extra_c`` compiled into one shared library, loaded.

    ``name`` names the entry (letters, digits, ``_``); ``cache`` defaults to :func:`cache_dir`.
    Loaded from the cache when a verified entry of the same key is there, else compiled (into
    the cache, else a temporary directory). None, after one line to ``warn``, when there is no
    compiler or nowhere to compile: evaluate ``functions`` on CasADi's virtual machine.
    Raises :class:`~gcs_hybrid.errors.KernelBuildError` when the compiler fails."""
    toolchain = Toolchain.find(flags)
    if toolchain is None:
        warn(f"no C compiler (set CC, or install cc or gcc): {name} runs on CasADi's virtual "
             f"machine (same numbers, slower)")
        return None
    source = generate_c(name, functions, extra_c)
    key = cache_key(source, toolchain)
    directory, file_name = cache or cache_dir(), f"{name}-{key[:16]}.so"
    try:
        lib = _cached(directory / file_name, key, warn)
        return lib if lib is not None else _build_into_cache(directory, file_name, source, key,
                                                             toolchain)
    except OSError as exc:
        warn(f"the kernel cache {directory} cannot be used ({_one_line(exc)}): {name} is "
             f"built in a temporary directory for this process")
    try:
        with tempfile.TemporaryDirectory(prefix="gcs-hybrid-") as tmp:
            return _build(Path(tmp), f"{name}.so", source, toolchain)[0]
    except OSError as exc:
        warn(f"no temporary directory can be used either ({_one_line(exc)}): {name} runs on "
             f"CasADi's virtual machine (same numbers, slower)")
        return None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _cached(lib: Path, key: str, warn: Warn) -> ctypes.CDLL | None:
    """The library at ``lib`` if its bytes match its record; None if there is no entry or it is
    damaged (then after one line to ``warn``). OSError if the directory cannot be read."""
    record = lib.with_suffix(".json")
    if not lib.exists() and not record.exists():
        return None
    try:
        why = Record.read(record).mismatch(Record.of(key, lib.read_bytes()))
    except (FileNotFoundError, ValueError) as exc:
        why = _one_line(exc)
    if why is None:
        return ctypes.CDLL(str(lib))
    warn(f"the cached {lib} is damaged ({why}): rebuilding it")
    return None


def _build_into_cache(directory: Path, file_name: str, source: str, key: str,
                      toolchain: Toolchain) -> ctypes.CDLL:
    """Compile into ``directory``, load the build, then publish it as the entry (atomically)."""
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        lib, out = _build(Path(tmp), file_name, source, toolchain)
        record = out.with_suffix(".json")
        record.write_text(json.dumps(asdict(Record.of(key, out.read_bytes()))))
        for path in (out, record):
            _sync(path)
            os.replace(path, directory / path.name)
    return lib


def _build(directory: Path, file_name: str, source: str,
           toolchain: Toolchain) -> tuple[ctypes.CDLL, Path]:
    """Compile ``source`` into ``directory/file_name`` and load it: (library, its path)."""
    src = directory / "source.c"
    src.write_text(source)
    proc = _run([toolchain.compiler, "-o", file_name, src.name, *toolchain.flags], directory)
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or ["no message"])[0][:200]
        raise KernelBuildError(f"compiling {file_name} with {toolchain.compiler} failed "
                               f"(status {proc.returncode}): {first}; set CC to a working C "
                               f"compiler")
    out = directory / file_name
    return ctypes.CDLL(str(out)), out


def _run(command: list[str], cwd: Path | None) -> subprocess.CompletedProcess:
    """Run the compiler; a compiler that cannot even be started is a KernelBuildError."""
    try:
        return subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise KernelBuildError(f"running the C compiler {command[0]} failed: {_one_line(exc)}; "
                               f"set CC to a working C compiler") from exc


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def c_entry(lib: ctypes.CDLL | None, name: str, *argtypes: Any) -> Any | None:
    """The C function ``name`` of ``lib``, returning an int status, with the arguments
    ``argtypes`` (ctypes types); None when ``lib`` is None (nothing compiled here)."""
    if lib is None:
        return None
    fn = getattr(lib, name)
    fn.argtypes, fn.restype = list(argtypes), ctypes.c_int
    return fn
