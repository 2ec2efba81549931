"""The in-flight fit of the model's errors: it converges on a plant unlike the model, and holding it closes the gap."""

import math

import numpy as np
import pytest

from controller.model_error import ModelErrorEstimator
from controller.nmpc import FormationNmpc
from controller.settings import ModelErrorSettings, NmpcSettings
from controller.vehicle_mission import VehicleMission
from mission.geometry import SlotOffset
from mission.physics import GRAVITY_M_S2
from mission.reference import ReferenceTrajectory, TurnSegment

TS = 0.5
ETA = 0.97
OFFSET_M_S = 3.0


class UnlikeTheModel:
    """A plant the NMPC's model gets wrong: it turns at 0.97 of g tan(roll) / v, and its airspeed loop is
    second order (a 1 s command filter, then a 2 s lag) settling 3 m/s above the command."""

    def __init__(self, x0, offset_m_s=OFFSET_M_S):
        self.x = np.array(x0, dtype=float)
        self.offset_m_s = offset_m_s
        self.shaped = self.x[3] - offset_m_s

    def _rates(self, x, shaped, u):
        psi, v, roll = x[2], x[3], x[4]
        return (np.array([v * math.cos(psi), v * math.sin(psi), ETA * GRAVITY_M_S2 * math.tan(roll) / v,
                          (shaped + self.offset_m_s - v) / 2.0, (u[1] - roll) / 0.6]), (u[0] - shaped) / 1.0)

    def advance(self, u, duration_s, h=0.01):
        for _ in range(int(round(duration_s / h))):  # explicit midpoint, fine enough at 100 Hz
            dx, ds = self._rates(self.x, self.shaped, u)
            dx2, ds2 = self._rates(self.x + h / 2 * dx, self.shaped + h / 2 * ds, u)
            self.x, self.shaped = self.x + h * dx2, self.shaped + h * ds2
        return self.x.copy()


def _excited_flight(estimator, seconds=180.0):
    """Roll commands of +-20 deg, airspeed commands stepping between 140 and 160 m/s."""
    plant = UnlikeTheModel([0.0, 0.0, 0.0, 150.0, 0.0])
    for k in range(int(seconds / TS)):
        t = k * TS
        u = np.array([150.0 + 10.0 * math.copysign(1.0, math.sin(2 * math.pi * t / 40.0)),
                      math.radians(20.0) * math.sin(2 * math.pi * t / 25.0)])
        before = plant.x.copy()
        estimator.update(before, u, plant.advance(u, TS))
    return estimator.correction


def test_turn_efficiency_converges_and_the_speed_stays_nominal_without_fit_speed():
    correction = _excited_flight(ModelErrorEstimator(ModelErrorSettings(enabled=True), 3.2, TS))
    assert correction.turn_efficiency == pytest.approx(ETA, abs=0.005)
    assert (correction.speed_lag_s, correction.speed_offset_m_s) == (3.2, 0.0)


def test_with_fit_speed_the_offset_and_an_effective_lag_of_the_second_order_loop_are_found():
    correction = _excited_flight(ModelErrorEstimator(ModelErrorSettings(enabled=True, fit_speed=True), 3.2, TS))
    assert correction.turn_efficiency == pytest.approx(ETA, abs=0.005)
    assert correction.speed_offset_m_s == pytest.approx(OFFSET_M_S, abs=0.5)
    assert 2.0 < correction.speed_lag_s < 4.5  # a first-order stand-in for the 1 s + 2 s cascade


def test_straight_steady_flight_teaches_nothing_and_the_prior_holds():
    """No turn, no speed change: the fit has no information and stays at the nominal model (no wind-up)."""
    estimator = ModelErrorEstimator(ModelErrorSettings(enabled=True, fit_speed=True), 3.2, TS)
    x = np.array([0.0, 0.0, 0.0, 150.0, 0.0])
    for _ in range(2000):
        after = x + np.array([75.0, 0.0, 0.0, 0.0, 0.0])
        estimator.update(x, np.array([150.0, 0.0]), after)
        x = after
    c = estimator.correction
    assert c.turn_efficiency == 1.0 and c.speed_lag_s == pytest.approx(3.2, rel=1e-9) and c.speed_offset_m_s == 0.0


def _turning_error(model_error: ModelErrorSettings, offset_m_s: float) -> tuple[float, object]:
    """(mean distance error over 60-120 s, the last correction) flying a 0.035 rad/s turn on the unlike plant."""
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0, (TurnSegment(0.0, 200.0, 0.035),), 0.035)
    mission = VehicleMission(0, SlotOffset(0.0, 0.0), ref)
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0, model_error=model_error), mission)
    roll = math.atan(150.0 * 0.035 / (ETA * GRAVITY_M_S2))
    plant = UnlikeTheModel([0.0, 0.0, 0.0, 150.0, roll], offset_m_s)
    errors, result = [], None
    for k in range(240):
        result = nmpc.step(k * TS, plant.x.copy())
        if k * TS >= 60.0:
            errors.append(result.distance_error_m)
        plant.advance(result.command, TS)
    return float(np.mean(errors)), result.model_correction


@pytest.mark.slow
def test_flying_the_fitted_turn_efficiency_closes_the_turn_gap():
    """Measured: 2.27 m without the fit, 0.05 m with it (speed loop without offset)."""
    without, none = _turning_error(ModelErrorSettings(), 0.0)
    with_fit, correction = _turning_error(ModelErrorSettings(enabled=True), 0.0)
    assert none is None and correction.turn_efficiency == pytest.approx(ETA, abs=0.005)
    assert without > 1.0 and with_fit < 0.1 * without


@pytest.mark.slow
def test_flying_the_fitted_speed_offset_closes_the_along_track_gap():
    """A loop settling 3 m/s fast: 7.77 m without, 7.29 m with the turn fit alone, 0.78 m with fit_speed."""
    without, _ = _turning_error(ModelErrorSettings(), OFFSET_M_S)
    turn_only, _ = _turning_error(ModelErrorSettings(enabled=True), OFFSET_M_S)
    with_speed, correction = _turning_error(ModelErrorSettings(enabled=True, fit_speed=True), OFFSET_M_S)
    assert correction.speed_offset_m_s == pytest.approx(OFFSET_M_S, abs=0.5)
    assert with_speed < 0.2 * without and turn_only > 0.8 * without
