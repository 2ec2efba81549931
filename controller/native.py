"""The NLP's casadi Functions as a C library: generated here, compiled by a compiler the caller hands in.

casadi evaluates SX Functions in a virtual machine, about ten nanoseconds an instruction; one
UAV's NLP (four neighbours' look-aheads, two obstacles, the RK4 model) takes 3,000
instructions for its cost and 25,000 for its Gauss-Newton Hessian (43,000 for sqpmethod's structured
one, ``controller.problem``). The same Functions
generated as C (``casadi.CodeGenerator``) and compiled with ``-O1`` solve about three times
faster and give the same bits: the generated code does the virtual machine's operations in its
order, and the compiler is asked for no floating-point contraction (no fused multiply-add).

The controller opens no process, so it does not compile: a ``CCompiler`` (``native.c_compiler``
is one) turns the sources into a shared library and returns its path, or None, and the
controller then keeps casadi's interpreter (the same numbers, slower). The key names the
Functions exactly (their serialised graphs and casadi's version), so a compiler can keep what
it built and find it again without the sources being generated. Build controllers from one
thread per process (as the runners and the agents do): two threads building the same problem at
once got different serialised graphs, so two keys and two compiles (each library right for its
own Functions, but the cache missed).
"""

from __future__ import annotations

import hashlib
import importlib
from pathlib import Path
from typing import Callable, Protocol, Sequence

import casadi as ca
import numpy as np

__all__ = ["CCompiler", "fingerprint", "problem_hint", "c_sources"]


class CCompiler(Protocol):
    """Compiles C sources to one shared library: ``(name, key, sources) -> path or None``.

    ``sources`` is called only if the library of ``key`` is not at hand; it returns
    ``{file stem: C source}``, each exporting the Function of that name. None: no library (the
    controller stays interpreted).

    A compiler may also remember keys (``native.c_compiler.CachedCCompiler`` does):
    ``note(name, hint, key)`` pairs a key with a ``hint``, a digest of what the Functions are
    built from (``problem_hint``), and ``recall(name, hint)`` answers the kept library of that
    key, or None. The controller then loads the library without building the Functions it
    compiles (0.2 s of a process's start: the key is the Functions' serialised graphs).
    """

    def __call__(self, name: str, key: str, sources: Callable[[], dict[str, str]]) -> str | None:
        """The path of the library of ``key`` named ``name``, or None."""


def fingerprint(functions: Sequence[ca.Function]) -> str:
    """A key that changes whenever any of ``functions`` or casadi's version does."""
    digest = hashlib.sha256(ca.__version__.encode())
    for function in functions:
        digest.update(b"\0" + function.serialize().encode())
    return digest.hexdigest()[:24]


def problem_hint(*parts: object) -> str:
    """A digest of everything an NLP's Functions are built from: ``parts`` (the settings and the numbers given to
    the build, by their ``repr``; arrays by their bytes), casadi's version, and the source of every module of the
    ``controller`` and ``mission`` packages (an edit to any gives a new hint, and so a build). Equal hints, equal
    Functions: a hint is paired with the key of the Functions once built (``CCompiler``'s ``note``)."""
    digest = hashlib.sha256(ca.__version__.encode())
    for part in parts:
        digest.update(b"\0" + (part.tobytes() + repr(part.dtype).encode() + repr(part.shape).encode()
                                if isinstance(part, np.ndarray) else repr(part).encode()))
    for package in ("controller", "mission"):
        folder = Path(importlib.import_module(package).__file__).parent
        for source in sorted(folder.glob("*.py")):
            digest.update(b"\0" + source.name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()[:32]


def c_sources(name: str, functions: Sequence[ca.Function]) -> dict[str, str]:
    """One C source per Function, each exporting it under its own name (``name`` prefixes their internals)."""
    out = {}
    for function in functions:
        generator = ca.CodeGenerator(f"{name}_{function.name()}", {"with_header": False})
        generator.add(function)
        out[function.name()] = f"/* casadi {ca.__version__} */\n" + generator.dump()
    return out
