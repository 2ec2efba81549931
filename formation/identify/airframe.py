"""Identify a JSBSim airframe's inner loop as the NMPC sees it: first-order roll and airspeed.

``identify_airframe`` trims the aircraft at the asked airspeed and altitude, flies roll
steps (0 -> +step -> -step -> 0) and airspeed steps (+step, back), and fits
y' = (u - y) / tau to each response (the NMPC's model), and y' = (u(t - d) - y) / tau with
a dead time d for information. ``write_time_constants`` puts the fitted taus into a
scenario file (``aircraft.alpha_roll_s`` and ``aircraft.alpha_v_s``), keeping its comments.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formation.identify.first_order_fit import FirstOrderFit, fit_first_order
from mission.geodetic import GeodeticOrigin
from sim.airframes import Airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams

__all__ = ["StepResponse", "AirframeIdentification", "identify_airframe", "write_time_constants",
           "PAPER_ALPHA_ROLL_S", "PAPER_ALPHA_V_S"]

PAPER_ALPHA_ROLL_S = 0.6
"""The paper's roll time constant, s."""
PAPER_ALPHA_V_S = 3.2
"""The paper's airspeed time constant, s."""
_FIT_DECIMATION = 6  # fit at 20 Hz: the time constants are >= 0.3 s


@dataclass(frozen=True)
class StepResponse:
    """One loop's response to its step schedule, sampled uniformly."""

    time_s: np.ndarray
    command: np.ndarray
    """The command in force over each sample's step (rad or m/s)."""
    response: np.ndarray
    """The flown roll (rad) or airspeed (m/s)."""

    def fit(self, max_delay_s: float = 0.0) -> FirstOrderFit:
        """The first-order fit of this response, with a dead time up to ``max_delay_s``."""
        dt = float(self.time_s[1] - self.time_s[0])
        return fit_first_order(self.command, self.response, dt, max_delay_s=max_delay_s)


@dataclass(frozen=True)
class AirframeIdentification:
    """The step responses of an airframe and the first-order fits of its roll and airspeed loops."""

    airframe: Airframe
    airspeed_m_s: float
    """Trim airspeed of the steps."""
    altitude_m: float
    """Altitude AMSL of the steps."""
    roll: StepResponse
    airspeed: StepResponse
    roll_fit: FirstOrderFit
    """Without dead time: the NMPC's model."""
    roll_fit_delayed: FirstOrderFit
    """With a dead time, for information."""
    airspeed_fit: FirstOrderFit
    """Without dead time: the NMPC's model."""
    airspeed_fit_delayed: FirstOrderFit
    """With a dead time, for information."""
    max_altitude_error_m: float
    """Largest departure from ``altitude_m`` during the steps."""
    max_sideslip_rad: float
    """Largest sideslip during the steps."""

    def table(self) -> str:
        """The fits as a text table, against the paper's time constants."""
        rows = [("loop", "tau (s)", "paper (s)", "rmse", "R^2", "with dead time: tau + delay (s)")]
        for name, fit, delayed, paper, unit, scale in (
            ("roll", self.roll_fit, self.roll_fit_delayed, PAPER_ALPHA_ROLL_S, "deg", math.degrees(1)),
            ("airspeed", self.airspeed_fit, self.airspeed_fit_delayed, PAPER_ALPHA_V_S, "m/s", 1.0),
        ):
            rows.append((name, f"{fit.tau_s:.2f}", f"{paper:.1f}", f"{fit.rmse * scale:.2f} {unit}", f"{fit.r2:.3f}",
                         f"{delayed.tau_s:.2f} + {delayed.delay_s:.2f}"))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        return "\n".join("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows)


def _fly_schedule(aircraft: JsbsimAircraft, schedule: list[tuple[float, float, float]], rate_hz: float):
    """Fly (airspeed, roll, seconds) segments; returns time, commands (n, 2), states (n, 5), altitude, sideslip."""
    t, cmd, states, alt, beta = [0.0], [schedule[0][:2]], [aircraft.state.copy()], [aircraft.altitude_m], [0.0]
    for airspeed, roll, seconds in schedule:
        path = aircraft.advance(np.array([airspeed, roll]), seconds)[1:]
        detail = aircraft.last_detail
        start = t[-1]
        t.extend(start + (np.arange(len(path)) + 1) / rate_hz)
        cmd.extend([(airspeed, roll)] * len(path))
        states.extend(path)
        alt.extend(detail.altitude_m)
        beta.extend(detail.sideslip_rad)
    # the command applied over step k is the one recorded at k + 1: shift so that command[k] acts on [k, k+1]
    cmd = np.array(cmd[1:] + cmd[-1:])
    return np.array(t), cmd, np.array(states), np.array(alt), np.array(beta)


def identify_airframe(airframe: Airframe, *, airspeed_m_s: float | None = None, altitude_m: float = 3000.0,
                      origin: GeodeticOrigin | None = None, roll_step_deg: float = 20.0,
                      airspeed_step_m_s: float = 10.0, max_delay_s: float = 1.0) -> AirframeIdentification:
    """Fly the step schedule on ``airframe`` and fit the NMPC's first-order loops."""
    v = airframe.reference_airspeed_m_s if airspeed_m_s is None else airspeed_m_s
    origin = origin or GeodeticOrigin(0.0, 0.0, 0.0)
    airframe.check_flyable(airspeed_min_m_s=v, airspeed_max_m_s=v + airspeed_step_m_s,
                           roll_max_rad=math.radians(roll_step_deg), altitude_m=altitude_m, what="the identification")
    params = JsbsimPlantParams(airframe, origin, altitude_m)
    aircraft = JsbsimAircraft(np.array([0.0, 0.0, 0.0, v, 0.0]), params, record_detail=True)
    r = math.radians(roll_step_deg)
    roll_schedule = [(v, 0.0, 2.0), (v, r, 8.0), (v, -r, 8.0), (v, 0.0, 8.0)]
    speed_schedule = [(v, 0.0, 2.0), (v + airspeed_step_m_s, 0.0, 30.0), (v, 0.0, 30.0)]
    t, cmd, x, alt, beta = _fly_schedule(aircraft, roll_schedule, params.rate_hz)
    roll = StepResponse(t[::_FIT_DECIMATION], cmd[::_FIT_DECIMATION, 1], x[::_FIT_DECIMATION, 4])
    max_alt_err = float(np.abs(alt - altitude_m).max())
    max_beta = float(np.abs(beta).max())
    t, cmd, x, alt, beta = _fly_schedule(aircraft, speed_schedule, params.rate_hz)
    speed = StepResponse(t[::_FIT_DECIMATION], cmd[::_FIT_DECIMATION, 0], x[::_FIT_DECIMATION, 3])
    return AirframeIdentification(
        airframe=airframe, airspeed_m_s=v, altitude_m=altitude_m, roll=roll, airspeed=speed,
        roll_fit=roll.fit(), roll_fit_delayed=roll.fit(max_delay_s),
        airspeed_fit=speed.fit(), airspeed_fit_delayed=speed.fit(max_delay_s),
        max_altitude_error_m=max(max_alt_err, float(np.abs(alt - altitude_m).max())),
        max_sideslip_rad=max(max_beta, float(np.abs(beta).max())),
    )


def write_time_constants(path: Path, alpha_roll_s: float, alpha_v_s: float) -> None:
    """Set ``aircraft.alpha_roll_s`` and ``aircraft.alpha_v_s`` in a scenario file, keeping everything else."""
    text = path.read_text(encoding="utf-8")
    section = re.search(r"^\[aircraft\][^\n]*\n(.*?)(?=^\[|\Z)", text, flags=re.S | re.M)
    if section is None:
        raise ValueError(f"{path}: no [aircraft] table to write the time constants into")
    body = section.group(1)
    for key, value in (("alpha_roll_s", alpha_roll_s), ("alpha_v_s", alpha_v_s)):
        pattern = re.compile(rf"^({key}\s*=\s*)[^#\n]*?(\s*(#.*)?)$", flags=re.M)
        if pattern.search(body) is None:
            raise ValueError(f"{path}: aircraft.{key} is missing")
        body = pattern.sub(lambda m: f"{m.group(1)}{value:.2f}{m.group(2)}", body, count=1)
    path.write_text(text[: section.start(1)] + body + text[section.end(1):], encoding="utf-8")
