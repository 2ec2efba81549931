"""What the model gets wrong about the aircraft, estimated from what the aircraft did (offset-free tracking).

The NMPC's model (eq. 2.1) turns at g tan(roll) / v and follows its airspeed command with a
first-order lag alpha_v. A real airframe does neither exactly. This module fits, step by step,
the three numbers of the model that absorb most of the difference:

* **turn efficiency** eta: the heading change over a step against g tan(roll) / v integrated
  over the step from the measured rolls at its two ends (trapezoid);
* **speed lag** alpha_v and **speed offset** d (``fit_speed``): the airspeed change over a step
  against the command held during it, v_k - v_{k-1} = a (v_cmd - v_{k-1}) + b, with
  a = 1 - exp(-Ts / alpha_v) and d = b / a (the airspeed the loop settles at, minus the command).
  Without ``fit_speed`` they stay nominal: measured on the JSBSim A-4 behind the inner loop, the
  fitted lag is 8-15 s (the loop answers small command changes late and turns bleed speed), and
  the model flying with it set the airspeed command swinging 138-153 m/s with an 8 s period.

Each fit is an exponentially weighted least-squares problem (memory ``memory_s``) regularised
towards the nominal model by ``prior_samples`` typical samples, solved in closed form every
step: no covariance to wind up when the flight is straight and steady (nothing to learn, the
prior holds the estimate), no gain to tune. The results are clipped to plausible ranges.
The estimate is fed to the model as the NLP parameter block ``model`` (:mod:`controller.problem`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.settings import ModelErrorSettings
from mission.physics import GRAVITY_M_S2, wrap_pi

__all__ = ["ModelCorrection", "ModelErrorEstimator"]

TURN_EFFICIENCY_RANGE = (0.8, 1.2)
SPEED_LAG_RANGE_S = (0.5, 20.0)
SPEED_OFFSET_MAX_M_S = 10.0
"""The estimate is clipped to these: beyond them the airframe is not the one the limits describe."""


@dataclass(frozen=True)
class ModelCorrection:
    """The three numbers the model flies with; the nominal model (eq. 2.1) is ``nominal(alpha_v)``."""

    turn_efficiency: float
    """eta: the heading rate is eta g tan(roll) / v."""
    speed_lag_s: float
    """alpha_v: the airspeed's first-order lag."""
    speed_offset_m_s: float
    """d: the airspeed settles at the command plus d."""

    @classmethod
    def nominal(cls, alpha_v_s: float) -> "ModelCorrection":
        """Eq. (2.1) as written: eta = 1, the settings' alpha_v, no offset."""
        return cls(1.0, alpha_v_s, 0.0)

    def as_parameters(self) -> tuple[float, float, float]:
        """[eta, alpha_v, offset]: the NLP parameter block ``model``."""
        return (self.turn_efficiency, self.speed_lag_s, self.speed_offset_m_s)


class ModelErrorEstimator:
    """The running fit of one aircraft (see the module's doc); feed it each step's measured state."""

    def __init__(self, settings: ModelErrorSettings, alpha_v_s: float, sample_time_s: float) -> None:
        self.settings = settings
        self._ts = sample_time_s
        self._alpha_v_s = alpha_v_s
        self._forget = math.exp(-sample_time_s / settings.memory_s)
        a0 = 1.0 - math.exp(-sample_time_s / alpha_v_s)
        self._speed_prior_mean = np.array([a0, 0.0])
        turn_scale = (sample_time_s * GRAVITY_M_S2 * math.tan(math.radians(10.0)) / 150.0) ** 2
        self._prior_turn = settings.prior_samples * turn_scale
        self._prior_speed = settings.prior_samples * np.diag([5.0**2, (5.0 * a0) ** 2])  # a 5 m/s step
        self._turn_s = 0.0  # sum of weighted regressor^2
        self._turn_r = 0.0  # sum of weighted regressor * measurement
        self._speed_s = np.zeros((2, 2))
        self._speed_r = np.zeros(2)
        self.correction = ModelCorrection.nominal(alpha_v_s)

    def update(self, before, command, after) -> ModelCorrection:
        """Take in one step: state ``before`` -> ``after`` (Ts apart) under ``command`` [v_cmd, roll_cmd]."""
        turn_model = 0.5 * self._ts * GRAVITY_M_S2 * (math.tan(before[4]) / max(before[3], 1.0)
                                                       + math.tan(after[4]) / max(after[3], 1.0))
        turn_seen = wrap_pi(float(after[2] - before[2]))
        phi = np.array([float(command[0] - before[3]), 1.0])
        dv = float(after[3] - before[3])
        if not all(math.isfinite(x) for x in (turn_model, turn_seen, dv, phi[0])):
            return self.correction
        lam = self._forget
        self._turn_s = lam * self._turn_s + turn_model * turn_model
        self._turn_r = lam * self._turn_r + turn_model * turn_seen
        if self.settings.fit_speed:
            self._speed_s = lam * self._speed_s + np.outer(phi, phi)
            self._speed_r = lam * self._speed_r + phi * dv
        self.correction = self._solve()
        return self.correction

    def _solve(self) -> ModelCorrection:
        eta = (self._turn_r + self._prior_turn) / (self._turn_s + self._prior_turn)
        eta = min(max(eta, TURN_EFFICIENCY_RANGE[0]), TURN_EFFICIENCY_RANGE[1])
        if not self.settings.fit_speed:
            return ModelCorrection(eta, self._alpha_v_s, 0.0)
        a, b = np.linalg.solve(self._speed_s + self._prior_speed, self._speed_r + self._prior_speed @ self._speed_prior_mean)
        slowest, fastest = (1.0 - math.exp(-self._ts / lag) for lag in (SPEED_LAG_RANGE_S[1], SPEED_LAG_RANGE_S[0]))
        a = min(max(float(a), slowest), fastest)
        offset = min(max(float(b) / a, -SPEED_OFFSET_MAX_M_S), SPEED_OFFSET_MAX_M_S)
        return ModelCorrection(eta, -self._ts / math.log(1.0 - a), offset)
