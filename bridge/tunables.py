"""The plant parameters a vehicle exposes as MAVLink parameters (FML_*), read and written for real."""

from __future__ import annotations

from dataclasses import replace
from types import MappingProxyType

from bridge.parameters import Tunable
from sim.jsbsim_plant import JsbsimAircraft
from sim.kinematic_plant import KinematicAircraft
from sim.plant import Plant

__all__ = ["JSBSIM_GAIN_PARAMS", "WIND_PARAMS", "tunables_for"]

JSBSIM_GAIN_PARAMS = MappingProxyType({
    "FML_ROLL_TC": "roll_shaping_s", "FML_ROLL_P": "roll_kp", "FML_ROLL_I": "roll_ki", "FML_ROLL_D": "roll_rate_kd",
    "FML_BETA_P": "beta_kp", "FML_YAW_D": "yaw_rate_kd", "FML_ALT_P": "altitude_kp", "FML_CLMB_P": "climb_rate_kp",
    "FML_CLMB_I": "climb_rate_ki", "FML_PTCH_D": "pitch_rate_kd", "FML_BANK_FF": "bank_lift_ff",
    "FML_ASPD_TC": "airspeed_shaping_s", "FML_ASPD_P": "airspeed_kp", "FML_ASPD_I": "airspeed_ki",
    "FML_SPDBRK_P": "speedbrake_kp",
})
_KINEMATIC_PARAMS = MappingProxyType({"FML_ALPHA_V": "alpha_v_s", "FML_ALPHA_ROLL": "alpha_roll_s"})
WIND_PARAMS = MappingProxyType({"SIM_WIND_SPD": ("speed_m_s", 0.0, 50.0), "SIM_WIND_DIR": ("from_deg", -360.0, 360.0)})
"""ArduPilot SITL's steady-wind parameters: speed (m/s) and the direction it blows from (deg), changed in flight."""


def _wind_tunables(aircraft: Plant) -> tuple[Tunable, ...]:
    """SIM_WIND_SPD and SIM_WIND_DIR of a plant that can change its wind in flight."""
    if not hasattr(aircraft, "set_wind"):
        return ()

    def writer(field):
        def write(value: float) -> None:
            aircraft.set_wind(replace(aircraft.wind, **{field: value}))
        return write
    return tuple(Tunable(name, (lambda f=field: getattr(aircraft.wind, f)), writer(field), low, high)
                 for name, (field, low, high) in WIND_PARAMS.items())


def tunables_for(aircraft: Plant) -> tuple[Tunable, ...]:
    """The inner-loop gains of a JSBSim aircraft, or the time constants of a kinematic one (none for another plant)."""
    if isinstance(aircraft, JsbsimAircraft):
        return tuple(Tunable(name, (lambda f=field: aircraft.gain(f)), (lambda v, f=field: aircraft.set_gain(f, v)),
                             0.0, 100.0) for name, field in JSBSIM_GAIN_PARAMS.items()) + _wind_tunables(aircraft)
    if isinstance(aircraft, KinematicAircraft):
        def writer(field):
            def write(value: float) -> None:
                aircraft.params = replace(aircraft.params, **{field: value})
            return write
        return tuple(Tunable(name, (lambda f=field: getattr(aircraft.params, f)), writer(field), 0.05, 60.0)
                     for name, field in _KINEMATIC_PARAMS.items()) + _wind_tunables(aircraft)
    return ()
