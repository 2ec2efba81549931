"""Fit the inner-loop model the NMPC assumes, y' = (u(t - delay) - y) / tau, to a recorded response.

Pure functions on sampled arrays (uniform step ``dt_s``): used on JSBSim step responses
(``formation identify-airframe``) and on logs. The model is simulated with its exact
zero-order-hold discretisation from the first measured value; tau is found by a bracketed
golden-section search on the squared error, for each candidate dead time on a grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["FirstOrderFit", "simulate_first_order", "fit_first_order", "golden_section_tau", "fit_quality"]


@dataclass(frozen=True)
class FirstOrderFit:
    """The fitted model y' = (u(t - delay_s) - y) / tau_s, and how well it fits."""

    tau_s: float
    """Time constant, s."""
    delay_s: float
    """Dead time, s (a whole number of samples)."""
    rmse: float
    """Root-mean-square error of the fitted response, in the response's unit."""
    r2: float
    """1 - SSE / SST: 1 is a perfect fit."""
    samples: int
    """Samples fitted."""


def simulate_first_order(u: np.ndarray, y0: float, dt_s: float, tau_s: float, delay_steps: int = 0) -> np.ndarray:
    """Response of y' = (u(t - delay) - y) / tau to the sampled input ``u`` (held over each step)."""
    a = math.exp(-dt_s / tau_s)
    u_delayed = np.concatenate([np.full(delay_steps, u[0]), u[: len(u) - delay_steps]]) if delay_steps else u
    y = np.empty(len(u))
    y[0] = y0
    for k in range(len(u) - 1):
        y[k + 1] = a * y[k] + (1.0 - a) * u_delayed[k]
    return y


def _sse(u, y, dt_s, tau_s, delay_steps) -> float:
    """Sum of squared errors of the model with ``tau_s`` and ``delay_steps`` against ``y``."""
    return float(np.sum((simulate_first_order(u, y[0], dt_s, tau_s, delay_steps) - y) ** 2))


def golden_section_tau(sse: Callable[[float], float], tau_bounds_s: tuple[float, float], iterations: int) -> float:
    """The tau (s) within ``tau_bounds_s`` that minimises ``sse(tau)``: golden-section search on log(tau).

    Assumes ``sse`` unimodal in log(tau); returns the middle of the last bracket after ``iterations`` steps.
    """
    lo, hi = math.log(tau_bounds_s[0]), math.log(tau_bounds_s[1])
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = sse(math.exp(c)), sse(math.exp(d))
    for _ in range(iterations):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = sse(math.exp(c))
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = sse(math.exp(d))
    return math.exp((lo + hi) / 2)


def fit_quality(sse: float, y: np.ndarray) -> tuple[float, float]:
    """(rmse, R^2) of a fit with sum of squared errors ``sse`` to the samples ``y`` (R^2 is NaN for a constant y)."""
    sst = float(np.sum((y - y.mean()) ** 2))
    return math.sqrt(sse / len(y)), (1.0 - sse / sst if sst > 0 else float("nan"))


def fit_first_order(u: np.ndarray, y: np.ndarray, dt_s: float, *, max_delay_s: float = 0.0,
                    tau_bounds_s: tuple[float, float] = (0.02, 60.0)) -> FirstOrderFit:
    """Least-squares tau (and dead time up to ``max_delay_s``) of ``y`` answering the command ``u``.

    ``u`` and ``y`` are sampled every ``dt_s`` seconds; tau is searched within ``tau_bounds_s``,
    the dead time over whole samples. Raises ValueError for arrays of different shapes, shorter
    than 10 samples, not finite, or a command that never changes.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1 or len(u) < 10:
        raise ValueError(f"need two 1-D arrays of the same length >= 10, got {u.shape} and {y.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError("command and response must be finite")
    if np.ptp(u) == 0:
        raise ValueError("the command never changes: nothing to fit")
    best = None
    for delay_steps in range(int(round(max_delay_s / dt_s)) + 1):
        tau = golden_section_tau(lambda tau_s: _sse(u, y, dt_s, tau_s, delay_steps), tau_bounds_s, 60)
        sse = _sse(u, y, dt_s, tau, delay_steps)
        if best is None or sse < best[0]:
            best = (sse, tau, delay_steps)
    sse, tau, delay_steps = best
    rmse, r2 = fit_quality(sse, y)
    return FirstOrderFit(tau_s=tau, delay_s=delay_steps * dt_s, rmse=rmse, r2=r2, samples=len(y))
