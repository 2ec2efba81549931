"""A C compiler with an on-disk cache: for the NLP (a ``controller.native.CCompiler``) and the kinematic plant.

The compiler is ``$CC``, else ``cc`` on the PATH, else the ``ziglang`` package from PyPI
(``pip install 'formation[compiled]'``), else none (the controller stays interpreted). Every C
file is compiled at once with the others (the machine's cores share them) with ``-O1`` and
``-ffp-contract=off`` (no fused multiply-add: the bits of casadi's interpreter), then linked.
Libraries are kept in ``$FORMATION_CACHE_DIR``, else ``$XDG_CACHE_HOME/formation``, else
``~/.cache/formation``, named by the controller's key and the compiler's command; a file lock
makes the first of several agents that start together compile while the others wait, and
the library appears by an atomic rename, whole or not at all.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Callable, Iterator, Sequence

__all__ = ["FLAGS", "CompileError", "find_c_compiler", "default_cache_dir", "CachedCCompiler"]

FLAGS = ("-O1", "-ffp-contract=off", "-fPIC")


class CompileError(RuntimeError):
    """The C compiler was found but failed on the generated code."""


def find_c_compiler() -> list[str] | None:
    """The command that compiles C here: ``$CC``, ``cc``, or ``python -m ziglang cc``; None if there is none."""
    chosen = os.environ.get("CC")
    if chosen:
        return chosen.split()
    if shutil.which("cc"):
        return ["cc"]
    if importlib.util.find_spec("ziglang") is None:  # the package ships the compiler's binary
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def default_cache_dir() -> Path:
    """``$FORMATION_CACHE_DIR``, else ``$XDG_CACHE_HOME/formation``, else ``~/.cache/formation``."""
    if os.environ.get("FORMATION_CACHE_DIR"):
        return Path(os.environ["FORMATION_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "formation"


class CachedCCompiler:
    """``controller.native.CCompiler``: compile once per key and compiler, then load from the cache.

    A compiler that fails is reported (a warning with its output) and answers None: the
    controller flies interpreted, with the same numbers.
    """

    def __init__(self, command: Sequence[str] | None = None, folder: Path | None = None, quiet: bool = False) -> None:
        """``command``: the compiler (default ``find_c_compiler()``); ``folder``: the cache (default
        ``default_cache_dir()``); ``quiet``: say nothing on stderr when compiling."""
        self.command = list(command) if command is not None else find_c_compiler()
        self.folder = Path(folder) if folder is not None else default_cache_dir()
        self.quiet = quiet

    def __call__(self, name: str, key: str, sources: Callable[[], dict[str, str]]) -> str | None:
        """The library of ``key`` (built from ``sources()`` unless kept), or None without a working compiler."""
        if not self.command:
            return None
        library = self._library(name, key)
        if library.exists():
            return str(library)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with _locked(library.with_suffix(".lock")):
                if not library.exists():  # else another process built it while this one waited
                    self._build(name, sources(), library)
        except (CompileError, OSError) as error:
            warnings.warn(f"{error}; {name} is not compiled (the same numbers, slower)", stacklevel=2)
            return None
        return str(library)

    def recall(self, name: str, hint: str) -> str | None:
        """The kept library of the key that ``note`` paired with ``hint``, or None (never paired, or not kept)."""
        if not self.command:
            return None
        try:
            key = (self.folder / f"{name}-hints" / hint).read_text(encoding="ascii").strip()
        except (OSError, UnicodeDecodeError):
            return None
        library = self._library(name, key) if key else None
        return str(library) if library is not None and library.exists() else None

    def note(self, name: str, hint: str, key: str) -> None:
        """Pair ``hint`` (a digest of what a library's Functions are built from) with the library's ``key``, for
        ``recall``: a process that asks by the hint need not build the Functions to learn their key. Atomic; a
        failure to write is no error (the next process builds and asks again)."""
        folder = self.folder / f"{name}-hints"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", dir=folder, delete=False, encoding="ascii") as handle:
                handle.write(key)
            os.replace(handle.name, folder / hint)
        except OSError:
            pass

    def _library(self, name: str, key: str) -> Path:
        tag = hashlib.sha256("\0".join([key, *self.command, *FLAGS]).encode()).hexdigest()[:24]
        return self.folder / f"{name}-{tag}.so"

    def _build(self, name: str, sources: dict[str, str], library: Path) -> None:
        start = time.perf_counter()
        if not self.quiet:
            print(f"compiling {name} ({len(sources)} C files) with {' '.join(self.command)}, once: kept in "
                  f"{self.folder} ...", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory(dir=self.folder) as work:
            objects = self._compile_all(sources, Path(work))
            built = Path(work) / library.name
            done = subprocess.run([*self.command, "-shared", *map(str, objects), "-o", str(built), "-lm"],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            self._check(done.returncode, done.stdout, "linking")
            os.replace(built, library)  # atomic: a reader sees no library or a whole one
        if not self.quiet:
            print(f"compiled {name} in {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)

    def _compile_all(self, sources: dict[str, str], work: Path) -> list[Path]:
        running = []
        for stem, source in sources.items():
            c_file = work / f"{stem}.c"
            c_file.write_text(source)
            obj = work / f"{stem}.o"
            running.append((obj, subprocess.Popen([*self.command, *FLAGS, "-c", str(c_file), "-o", str(obj)],
                                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)))
        for obj, process in running:
            output, _ = process.communicate()
            self._check(process.returncode, output, f"{obj.stem}.c")
        return [obj for obj, _ in running]

    def _check(self, returncode: int, output: str, what: str) -> None:
        if returncode != 0:
            raise CompileError(f"{' '.join(self.command)} failed on the generated code ({what}, exit {returncode}): "
                               f"{(output or '').strip()[-2000:]}")


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
