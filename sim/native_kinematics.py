"""The kinematic plant's RK4 for a fleet in C: ``propagate_many``'s numbers, bit for bit, 50 times faster.

``propagate_many`` spends its time in numpy's per-call overhead: 50 fine steps of four stages,
each a dozen numpy calls on arrays of a few aircraft, about 2 ms a control step for five of
them, a third of a paper_arrow run. The same arithmetic written out in C, operation by
operation in the order numpy does it (``h / 2 * k`` is (h / 2) k, the final sum left to right),
compiled without floating-point contraction and with the libm that ``math`` uses, gives the
same bits (``tests/sim/test_native_kinematics.py``). It is built once per machine by a
``native.c_compiler.CachedCCompiler``; without a C compiler, ``load`` answers None and the fleet
keeps numpy. Only still air or a steady wind: gusts (a wind that changes within the step) go
through numpy.
"""

from __future__ import annotations

import ctypes
import hashlib

import numpy as np

from mission.physics import GRAVITY_M_S2
from mission.wind import Wind
from native.c_compiler import CachedCCompiler
from sim.kinematic_plant import KinematicPlantParams

__all__ = ["NativeKinematics"]

_SOURCE = r"""
#include <math.h>

/* Eq. (2.1) with first-order loops, RK4 at fixed step h, for n aircraft in a steady wind (w_n, w_e).
   x0: (n, 5) [north, east, psi, v, roll]; u: (n, 2) [v_cmd, roll_cmd]; out: (steps + 1, n, 5). */
static void rates(const double *x, const double *u, double g, double alpha_v, double alpha_roll,
                  double w_n, double w_e, double *k) {
    double psi = x[2], v = x[3], roll = x[4];
    k[0] = v * cos(psi) + w_n;
    k[1] = v * sin(psi) + w_e;
    k[2] = g * tan(roll) / v;
    k[3] = (u[0] - v) / alpha_v;
    k[4] = (u[1] - roll) / alpha_roll;
}

void formation_kinematic_rk4(int n, int steps, double h, double g, double alpha_v, double alpha_roll,
                             double w_n, double w_e, const double *x0, const double *u, double *out) {
    const double h2 = h / 2, h6 = h / 6;
    for (int a = 0; a < n; ++a) {
        double x[5], s[5], k1[5], k2[5], k3[5], k4[5];
        const double *ua = u + 2 * a;
        for (int c = 0; c < 5; ++c) { x[c] = x0[5 * a + c]; out[5 * a + c] = x[c]; }
        for (int i = 0; i < steps; ++i) {
            rates(x, ua, g, alpha_v, alpha_roll, w_n, w_e, k1);
            for (int c = 0; c < 5; ++c) s[c] = x[c] + h2 * k1[c];
            rates(s, ua, g, alpha_v, alpha_roll, w_n, w_e, k2);
            for (int c = 0; c < 5; ++c) s[c] = x[c] + h2 * k2[c];
            rates(s, ua, g, alpha_v, alpha_roll, w_n, w_e, k3);
            for (int c = 0; c < 5; ++c) s[c] = x[c] + h * k3[c];
            rates(s, ua, g, alpha_v, alpha_roll, w_n, w_e, k4);
            double *row = out + ((long)(i + 1) * n + a) * 5;
            for (int c = 0; c < 5; ++c) {
                double sum = k1[c] + 2 * k2[c];
                sum = sum + 2 * k3[c];
                sum = sum + k4[c];
                x[c] = x[c] + h6 * sum;
                row[c] = x[c];
            }
        }
    }
}
"""

_DOUBLES = ctypes.POINTER(ctypes.c_double)


class NativeKinematics:
    """The compiled fleet integrator; ``load`` it, then ``propagate_many`` as ``sim.kinematic_plant``'s."""

    def __init__(self, library_path: str) -> None:
        self.library_path = library_path
        self._rk4 = ctypes.CDLL(library_path).formation_kinematic_rk4
        self._rk4.restype = None
        self._rk4.argtypes = [ctypes.c_int, ctypes.c_int, *(ctypes.c_double,) * 6, _DOUBLES, _DOUBLES, _DOUBLES]

    @classmethod
    def load(cls, compiler: CachedCCompiler | None = None) -> NativeKinematics | None:
        """The integrator built (or found) by ``compiler`` (a default ``CachedCCompiler``); None without one."""
        compiler = compiler if compiler is not None else CachedCCompiler()
        key = hashlib.sha256(_SOURCE.encode()).hexdigest()[:24]
        path = compiler("formation_kinematics", key, lambda: {"kinematics": _SOURCE})
        return cls(path) if path is not None else None

    def propagate_many(self, states: np.ndarray, commands: np.ndarray, duration_s: float,
                       params: KinematicPlantParams, wind: Wind | None = None) -> np.ndarray | None:
        """``sim.kinematic_plant.propagate_many`` (shape (steps + 1, n, 5)), or None in a wind that is not steady."""
        if wind is not None and not (wind.gust_m_s == 0 and wind.turbulence == "none"):
            return None
        steps = max(1, int(round(duration_s / params.step_s)))
        h = duration_s / steps
        x = np.ascontiguousarray(states, dtype=float)
        u = np.ascontiguousarray(commands, dtype=float)
        if x.ndim != 2 or x.shape[1] != 5 or u.shape != (len(x), 2):
            raise ValueError(f"states must be (n, 5) and commands (n, 2), got {x.shape} and {u.shape}")
        w_n, w_e = (0.0, 0.0) if wind is None else (float(v) for v in wind.steady_ne)
        out = np.empty((steps + 1, len(x), 5))
        self._rk4(len(x), steps, h, GRAVITY_M_S2, params.alpha_v_s, params.alpha_roll_s, w_n, w_e,
                  x.ctypes.data_as(_DOUBLES), u.ctypes.data_as(_DOUBLES), out.ctypes.data_as(_DOUBLES))
        return out
