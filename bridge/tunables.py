"""The plant, wind and sensor settings a vehicle exposes as MAVLink parameters (FML_*, SIM_*), read and written for real."""

from __future__ import annotations

import math
from dataclasses import replace
from types import MappingProxyType

from bridge.parameters import Tunable
from sim.jsbsim_plant import JsbsimAircraft
from sim.kinematic_plant import KinematicAircraft
from sim.plant import Plant
from sim.plant_process import PlantProcess
from sim.sensors import SensorModel

__all__ = ["JSBSIM_GAIN_PARAMS", "WIND_PARAMS", "SENSOR_PARAMS", "tunables_for", "tunables_in_child", "sensor_tunables"]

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


SENSOR_PARAMS = MappingProxyType({
    "SIM_GPS_HZ": ("gps_rate_hz", 1.0, 100.0),
    "SIM_GPS_LAG_MS": ("gps_lag_s", 1e-3, 2000.0),
    "SIM_GPS_NOISE": ("gps_noise_m", 1.0, 100.0),
    "SIM_GPS_VNOISE": ("gps_velocity_noise_m_s", 1.0, 10.0),
    "SIM_ARSPD_RND": ("airspeed_noise_m_s", 1.0, 20.0),
    "SIM_ATT_RND_DEG": ("attitude_noise_rad", math.pi / 180.0, 10.0),
})
"""Parameter -> (``SensorParams`` field, field units per parameter unit, largest value). SIM_GPS_HZ, SIM_GPS_LAG_MS,
SIM_GPS_NOISE and SIM_ARSPD_RND are ArduPilot SITL's names; SIM_GPS_VNOISE and SIM_ATT_RND_DEG are the project's.
SIM_GPS_HZ 0 is the ideal receiver (a fix at every message)."""


def tunables_in_child(plants: PlantProcess, index: int) -> tuple[Tunable, ...]:
    """``tunables_for`` of aircraft ``index`` of a plant process (built there by ``settings_of=tunables_for``): each
    reads its value when built, each write goes to the aircraft in the child, before its next step."""
    def writer(name):
        def write(value: float) -> None:
            plants.write_setting(index, name, value)
        return write
    return tuple(Tunable(name, (lambda v=value: v), writer(name), low, high)
                 for name, value, low, high in plants.aircraft[index].settings)


def sensor_tunables(sensors: SensorModel) -> tuple[Tunable, ...]:
    """The ``SENSOR_PARAMS`` of one vehicle's sensors, read and written for real (0 to the table's largest value)."""
    def writer(field, scale):
        def write(value: float) -> None:
            sensors.params = replace(sensors.params, **{field: value * scale})
        return write
    return tuple(Tunable(name, (lambda f=field, k=scale: getattr(sensors.params, f) / k), writer(field, scale), 0.0, high)
                 for name, (field, scale, high) in SENSOR_PARAMS.items())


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
