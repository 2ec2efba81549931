"""A casadi Function called on numpy arrays bound to it once, without converting anything per call.

Calling a casadi Function from Python converts every numpy argument to a DM and every result
back (26 us for one 170-vector, a trivial Function, on the 2-core bench machine); the NMPC's
three calls a step spent more time so than its solver did. casadi's ``Function.buffer()`` binds
contiguous buffers instead: the arrays here are the Function's inputs and outputs, read and
written in place (0.2 us a call for the same Function). The numbers are the same: it is the same
evaluation.
"""

from __future__ import annotations

from typing import Callable, Mapping

import casadi as ca
import numpy as np

__all__ = ["BoundFunction"]


class BoundFunction:
    """``function`` with its inputs and outputs as numpy arrays of their nonzeros (column-major)."""

    def __init__(self, function: ca.Function, clock: Callable[[], float] | None = None,
                 inputs: Mapping[int, np.ndarray] | None = None) -> None:
        """``clock`` (seconds, e.g. ``time.perf_counter``) times each call into ``wall_s``; without one it is NaN.

        ``inputs``: arrays to bind as those inputs (by index) instead of new ones, float64, contiguous, of the
        input's size; an array shared so by several Functions is written once for all of them. A call that passes
        an input's own array leaves it as it is.
        """
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"{function.name()}: output {function.name_out(i)} is sparse; densify it to bind it")
        self.names_in = tuple(function.name_in())
        self.names_out = tuple(function.name_out())
        self.wall_s = float("nan")
        """Wall time of the last evaluation, by the clock given (a bound call records no ``t_wall_total``)."""
        self._clock = clock
        self._buffer, self._evaluate = function.buffer()
        given = dict(inputs or {})
        for i, array in given.items():
            if not (0 <= i < function.n_in() and isinstance(array, np.ndarray) and array.dtype == np.float64
                    and array.flags.c_contiguous and array.shape == (function.nnz_in(i),)):
                raise ValueError(f"{function.name()}: input {i} must be a contiguous float64 array of shape "
                                 f"({function.nnz_in(i) if 0 <= i < function.n_in() else '?'},)")
        self.inputs = [given.get(i, np.zeros(function.nnz_in(i))) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array))

    def __call__(self, *args) -> list[np.ndarray]:
        """Evaluate at ``args`` (arrays or scalars, one per input, broadcast into its nonzeros).

        Returns the output arrays themselves: the next call overwrites them (copy what is kept).
        A Function that raises (a solver told to raise on failure, ``controller.solvers``) raises here, its outputs
        written and ``wall_s`` set all the same.
        """
        for array, value in zip(self.inputs, args, strict=True):
            if value is not array:
                array[:] = value
        if self._clock is None:
            self._evaluate()
            return self.outputs
        start = self._clock()
        try:
            self._evaluate()
        finally:
            self.wall_s = self._clock() - start
        return self.outputs

    def stats(self) -> dict:
        """The Function's statistics of the last call (a solver's return status, iterations, timings but the total)."""
        return self._buffer.stats()
