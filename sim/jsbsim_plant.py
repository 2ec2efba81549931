"""A JSBSim aircraft behind the paper's inner loop, with the kinematic plant's interface.

``JsbsimAircraft(initial_state, params)`` loads a shipped JSBSim model with the project's own
autopilot system (``sim/systems/formation_inner_loop.xml``) appended to it, places it at the
scenario state (latitude/longitude from the formation's geodetic origin, heading, true
airspeed, altitude), starts its engines, trims it in level flight and engages the inner loop.
``advance(command, duration_s)`` flies the command ``[airspeed_m_s, roll_rad]`` at the
model's native rate and returns the states at every JSBSim step, like the kinematic plant.

State ``[north_m, east_m, psi_rad, v_m_s, roll_rad]``: NED position about the origin, the
air-relative course (the direction of the velocity through the air mass, unwrapped,
continuous), true airspeed, roll. In still air the course is JSBSim's ground track and the
airspeed is the ground speed. The course, not the heading: the model's psi is the
direction of motion, and the two differ by the sideslip (about 0.8 deg in a 17 deg turn of the
A-4, enough to hold every aircraft 15-17 m outside its slot). ``snapshot`` keeps the heading.

Wind (``mission.wind.Wind``): the steady wind is set through JSBSim's initial conditions, so
that the trim is flown in it (the ground velocity set as air velocity plus wind: JSBSim
1.3.3's ``ic/vt-fps`` reads the wind with the wrong sign, ``run_ic`` and the trim do not);
gusts are the same one-minus-cosine gusts as the kinematic plant's, set each step as
``atmosphere/gust-*``; turbulence is JSBSim's Tustin model with MIL-F-8785C intensities
(``atmosphere/turb-type`` 4), seeded per aircraft by ``atmosphere/randomseed``.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType

import jsbsim
import numpy as np

from mission.geodetic import GeodeticOrigin, geodetic_from_ned, ned_from_geodetic, wrap_180
from mission.physics import nearest_angle
from mission.wind import Wind
from sim.airframes import Airframe, AirframeError
from sim.plant import checked_altitude, checked_initial_state
from sim.snapshot import AircraftSnapshot
from sim.units import fps_to_m_s, ft_to_m, m_s_to_fps, m_to_ft

__all__ = ["INNER_LOOP_XML", "JsbsimPlantParams", "JsbsimAircraft", "FlightDetail", "TrimError"]

INNER_LOOP_XML = Path(__file__).with_name("systems") / "formation_inner_loop.xml"
"""The project's inner loop, appended as a JSBSim system to every model it flies."""
_SYSTEM_NAME = INNER_LOOP_XML.stem
_STATE_PROPERTIES = ("position/lat-geod-deg", "position/long-gc-deg", "flight-path/psi-gt-rad", "velocities/vtrue-fps",
                     "attitude/phi-rad")
_DETAIL_PROPERTIES = ("position/h-sl-ft", "aero/beta-rad", "attitude/theta-rad")
_SNAPSHOT_PROPERTIES = ("attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad", "velocities/p-rad_sec",
                        "velocities/q-rad_sec", "velocities/r-rad_sec", "velocities/vtrue-fps", "velocities/v-north-fps",
                        "velocities/v-east-fps", "velocities/v-down-fps", "fcs/throttle-cmd-norm[0]")
_AIR_PROPERTIES = ("velocities/v-north-fps", "velocities/v-east-fps", "atmosphere/total-wind-north-fps",
                   "atmosphere/total-wind-east-fps")
TURBULENCE = MappingProxyType({"light": (3, 15.0), "moderate": (4, 30.0), "severe": (6, 45.0)})
"""Severity -> (JSBSim milspec severity: probability of exceedance 1e-2, 1e-3, 1e-5; wind at 20 ft, kt),
MIL-F-8785C's light, moderate and severe turbulence."""
_KT_TO_FPS = 1852.0 / 3600.0 / 0.3048


class TrimError(AirframeError):
    """JSBSim could not trim the aircraft at the asked state."""


@dataclass(frozen=True)
class JsbsimPlantParams:
    """Which airframe flies, about which origin, at which altitude and JSBSim rate."""

    airframe: Airframe
    origin: GeodeticOrigin
    altitude_m: float
    """Flight altitude above mean sea level, held by the inner loop."""
    rate_hz: float = 120.0
    """JSBSim integration rate (the shipped models' native 120 Hz)."""
    wind: Wind = Wind()
    """The weather every aircraft flies in (still air by default)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 10.0 <= self.rate_hz <= 1000.0):
            raise ValueError(f"JsbsimPlantParams.rate_hz must be within [10, 1000], got {self.rate_hz!r}")
        if not math.isfinite(self.altitude_m):
            raise ValueError(f"JsbsimPlantParams.altitude_m must be finite, got {self.altitude_m!r}")

    @property
    def step_s(self) -> float:
        """One JSBSim step, s."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class FlightDetail:
    """What ``advance`` flew besides the state, at the same fine steps."""

    altitude_m: np.ndarray
    sideslip_rad: np.ndarray
    pitch_rad: np.ndarray


def _with_inner_loop(model: str, root: Path, workdir: Path) -> Path:
    """An aircraft directory holding ``model`` with the inner-loop system appended; returns it."""
    source = root / "aircraft" / model
    if not (source / f"{model}.xml").is_file():
        raise AirframeError(f"JSBSim has no aircraft {model!r} under {root / 'aircraft'}")
    target = workdir / "aircraft" / model
    target.mkdir(parents=True)
    for entry in source.iterdir():
        if entry.name != f"{model}.xml":
            os.symlink(entry, target / entry.name)
    os.symlink(INNER_LOOP_XML, target / INNER_LOOP_XML.name)
    text = (source / f"{model}.xml").read_text(encoding="utf-8")
    end = text.rindex("</fdm_config>")
    (target / f"{model}.xml").write_text(f'{text[:end]}  <system file="{_SYSTEM_NAME}"/>\n{text[end:]}', encoding="utf-8")
    return workdir / "aircraft"


def load_with_inner_loop(model: str, rate_hz: float = 120.0) -> "jsbsim.FGFDMExec":
    """A headless FGFDMExec with ``model`` and the inner loop loaded (nothing initialised yet)."""
    jsbsim.FGJSBBase().debug_lvl = 0  # no banner, no load chatter on stdout
    root = Path(jsbsim.get_default_root_dir())
    fdm = jsbsim.FGFDMExec(str(root), None)
    fdm.set_debug_level(0)
    workdir = Path(tempfile.mkdtemp(prefix="formation-jsbsim-"))
    try:
        fdm.set_aircraft_path(str(_with_inner_loop(model, root, workdir)))
        if not fdm.load_model(model):
            raise AirframeError(f"JSBSim failed to load aircraft {model!r} with {INNER_LOOP_XML.name}")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)  # JSBSim has read every file by now
    if not fdm.get_property_manager().hasNode("formation/engaged"):
        raise AirframeError(f"{model}: {INNER_LOOP_XML.name} did not load")
    fdm.disable_output()  # some models (c172x) declare CSV outputs of their own
    fdm.set_dt(1.0 / rate_hz)
    return fdm


class JsbsimAircraft:
    """One JSBSim aircraft flown by the inner loop: holds its state, advances under a command (a ``sim.plant.Plant``)."""

    kind = "jsbsim"

    def __init__(self, initial_state: np.ndarray, params: JsbsimPlantParams, record_detail: bool = False,
                 turbulence_seed: int = 0) -> None:
        initial_state = checked_initial_state(initial_state)
        self.params = params
        airframe = params.airframe
        north, east, psi, v, _ = initial_state
        self.fdm = fdm = load_with_inner_loop(airframe.model, params.rate_hz)
        lat, lon, _ = geodetic_from_ned(params.origin, north, east)
        fdm["ic/lat-geod-deg"] = float(lat)
        fdm["ic/long-gc-deg"] = float(lon)
        fdm["ic/h-sl-ft"] = m_to_ft(params.altitude_m)
        fdm["ic/psi-true-deg"] = math.degrees(psi) % 360.0
        fdm["ic/vt-fps"] = m_s_to_fps(v)
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/gamma-deg"] = 0.0
        wind = params.wind
        self._windy = not wind.still
        if self._windy:
            self._set_initial_wind(psi, v)
        if airframe.piston:
            fdm["fcs/mixture-cmd-norm"] = 1.0
            fdm["propulsion/magneto_cmd"] = 3
        fdm["propulsion/set-running"] = -1
        for name, value in airframe.gains.properties().items():
            fdm[name] = value
        fdm["formation/limits/roll-max-rad"] = math.radians(airframe.roll_max_deg)
        fdm["formation/limits/airspeed-min-mps"] = airframe.airspeed_min_m_s
        fdm["formation/limits/airspeed-max-mps"] = airframe.airspeed_max_m_s
        fdm["formation/limits/climb-rate-max-fps"] = m_s_to_fps(airframe.climb_rate_max_m_s)
        fdm["formation/limits/altitude-min-ft"] = m_to_ft(airframe.altitude_min_m)
        fdm["formation/limits/altitude-max-ft"] = m_to_ft(airframe.altitude_max_m)
        self._set_altitude_ft = fdm.get_property_manager().get_node("formation/altitude-cmd-ft").set_double_value
        self.set_altitude(params.altitude_m)
        fdm["formation/airspeed-cmd-mps"] = v
        fdm["formation/trim/airspeed-mps"] = v
        fdm["formation/roll-cmd-rad"] = 0.0
        fdm["formation/engaged"] = 0
        if not fdm.run_ic():
            raise TrimError(f"{airframe.spec}: JSBSim refused the initial conditions at {v:g} m/s, {params.altitude_m:g} m")
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError:
            raise TrimError(f"{airframe.spec} cannot trim in level flight at {v:g} m/s true airspeed and "
                            f"{params.altitude_m:g} m") from None
        for surface in ("aileron", "elevator", "rudder"):
            fdm[f"formation/trim/{surface}"] = fdm[f"fcs/{surface}-cmd-norm"]
        fdm["formation/trim/throttle"] = fdm["fcs/throttle-cmd-norm[0]"]
        rho_slug_ft3 = fdm["atmosphere/rho-slugs_ft3"]
        fdm["formation/gains/qbar-ref-psf"] = 0.5 * rho_slug_ft3 * m_s_to_fps(airframe.reference_airspeed_m_s) ** 2
        fdm["formation/engaged"] = 1
        if wind.vertical_m_s:
            fdm["atmosphere/wind-down-fps"] = m_s_to_fps(-wind.vertical_m_s)  # after the trim, which resets it
        if wind.turbulence != "none":
            severity, wind_20ft_kt = TURBULENCE[wind.turbulence]
            fdm["atmosphere/randomseed"] = int(turbulence_seed)
            fdm["atmosphere/turb-type"] = 4  # Tustin
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind_20ft_kt * _KT_TO_FPS
            fdm["atmosphere/turbulence/milspec/severity"] = severity
        manager = fdm.get_property_manager()
        self._air_getters = tuple(manager.get_node(p).get_double_value for p in _AIR_PROPERTIES)
        self._run = self._gusty_run if wind.gust_m_s > 0 else fdm.run
        self._state_getters = tuple(manager.get_node(p).get_double_value for p in _STATE_PROPERTIES)
        if self._windy:
            self._state_getters = (*self._state_getters[:2], self._air_course, *self._state_getters[3:])
        self._detail_getters = tuple(manager.get_node(p).get_double_value for p in _DETAIL_PROPERTIES)
        self._snapshot_getters = tuple(manager.get_node(p).get_double_value for p in _SNAPSHOT_PROPERTIES)
        self._set_airspeed = manager.get_node("formation/airspeed-cmd-mps").set_double_value
        self._set_roll = manager.get_node("formation/roll-cmd-rad").set_double_value
        k_north, k_east = params.origin.metres_per_rad
        self._flat_earth = (params.origin.latitude_deg, params.origin.longitude_deg,
                            math.radians(k_north), math.radians(k_east))  # ned_from_geodetic, per degree
        self._psi_unwrapped = psi
        self.state = self._read_state(np.array([[g() for g in self._state_getters]]))[-1]
        self.record_detail = record_detail
        self.last_detail: FlightDetail | None = None

    def _set_initial_wind(self, psi: float, airspeed_m_s: float) -> None:
        """The steady wind into the initial conditions, the ground velocity = air velocity + wind."""
        fdm = self.fdm
        wind = self.params.wind
        wind_n, wind_e = wind.steady_ne
        if math.hypot(wind_n, wind_e) > 0:
            fdm["ic/vw-mag-fps"] = m_s_to_fps(math.hypot(wind_n, wind_e))
            fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(wind_e, wind_n))  # where the air goes (JSBSim's sense)
        fdm["ic/vn-fps"] = m_s_to_fps(airspeed_m_s * math.cos(psi) + wind_n)
        fdm["ic/ve-fps"] = m_s_to_fps(airspeed_m_s * math.sin(psi) + wind_e)
        fdm["ic/vd-fps"] = 0.0

    def _air_course(self) -> float:
        """The direction of the velocity through the air (ground velocity minus the total wind), rad."""
        v_n, v_e, wind_n, wind_e = (g() for g in self._air_getters)
        return math.atan2(v_e - wind_e, v_n - wind_n)

    def _gusty_run(self) -> bool:
        """One JSBSim step with the gust of this instant set first."""
        wind = self.params.wind
        gust_n, gust_e = wind.horizontal_ne(self.time_s) - wind.steady_ne
        self.fdm["atmosphere/gust-north-fps"] = m_s_to_fps(gust_n)
        self.fdm["atmosphere/gust-east-fps"] = m_s_to_fps(gust_e)
        return self.fdm.run()

    @property
    def wind(self) -> Wind:
        """The weather flown in now (the scenario's, or SIM_WIND_SPD / SIM_WIND_DIR's since)."""
        return self.params.wind

    @property
    def time_s(self) -> float:
        """JSBSim's simulated time since the start (the gusts' clock)."""
        return self.fdm["simulation/sim-time-sec"]

    def set_wind(self, wind: Wind) -> None:
        """Change the steady wind (speed, direction, vertical) from now on; gusts and turbulence stay as built.

        In flight the wind goes straight into ``atmosphere/wind-*`` (only the initial conditions
        need the detour of ``_set_initial_wind``); the aircraft meets it as a step, as in ArduPilot
        SITL when SIM_WIND_SPD is changed.
        """
        wind_n, wind_e = wind.steady_ne
        self.fdm["atmosphere/wind-north-fps"] = m_s_to_fps(wind_n)
        self.fdm["atmosphere/wind-east-fps"] = m_s_to_fps(wind_e)
        self.fdm["atmosphere/wind-down-fps"] = m_s_to_fps(-wind.vertical_m_s)
        steady = replace(self.params.wind, speed_m_s=wind.speed_m_s, from_deg=wind.from_deg,
                         vertical_m_s=wind.vertical_m_s)
        self.params = replace(self.params, wind=steady)
        if not self._windy and not steady.still:
            self._windy = True
            self._state_getters = (*self._state_getters[:2], self._air_course, *self._state_getters[3:])

    def set_altitude(self, altitude_m: float) -> None:
        """The altitude (AMSL) the elevator holds; the inner loop clamps it to the airframe's band."""
        self._set_altitude_ft(m_to_ft(checked_altitude(altitude_m)))

    def _read_state(self, raw: np.ndarray) -> np.ndarray:
        north, east, _ = ned_from_geodetic(self.params.origin, raw[:, 0], raw[:, 1], 0.0)
        psi = np.unwrap(np.concatenate([[self._psi_unwrapped], raw[:, 2]]))[1:]  # continuous from the last state
        self._psi_unwrapped = float(psi[-1])
        return np.column_stack([north, east, psi, fps_to_m_s(raw[:, 3]), raw[:, 4]])

    def _command(self, command: np.ndarray, duration_s: float) -> int:
        """Set the inner loop's commands; returns the number of JSBSim steps in ``duration_s``."""
        airspeed, roll = float(command[0]), float(command[1])
        if not (math.isfinite(airspeed) and math.isfinite(roll)):
            raise ValueError(f"command must be finite, got {command}")
        self._set_airspeed(airspeed)
        self._set_roll(roll)
        return max(1, int(round(duration_s * self.params.rate_hz)))

    def advance(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Fly ``duration_s`` holding ``command``; returns the states at every JSBSim step (first = now).

        With ``record_detail``, ``last_detail`` holds altitude, sideslip and pitch at the same steps.
        """
        steps = self._command(command, duration_s)
        run = self._run
        lat, lon, psi, vt, phi = self._state_getters
        rows = []
        append = rows.append
        if self.record_detail:
            alt, beta, theta = self._detail_getters
            detail = []
            for _ in range(steps):
                run()
                append((lat(), lon(), psi(), vt(), phi()))
                detail.append((alt(), beta(), theta()))
            d = np.array(detail)
            self.last_detail = FlightDetail(altitude_m=ft_to_m(d[:, 0]), sideslip_rad=d[:, 1], pitch_rad=d[:, 2])
        else:
            for _ in range(steps):
                run()
                append((lat(), lon(), psi(), vt(), phi()))
        path = np.vstack([self.state[None, :], self._read_state(np.array(rows))])
        self.state = path[-1].copy()
        return path

    def advance_positions(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Like ``advance``, but returns only the (north, east) positions at every JSBSim step.

        What the runner's truth monitor needs, read out at 2 properties per step instead of 5
        (this is the runner's hot loop: see the README's "JSBSim speed"). ``state`` is the full
        state at the end, as after ``advance``.
        """
        steps = self._command(command, duration_s)
        run = self._run
        lat, lon = self._state_getters[:2]
        rows = [(run(), lat(), lon()) for _ in range(steps)]  # a comprehension: the cheapest Python loop
        # ``_north_east`` on each row's floats: the same operations as on the column arrays (numpy's remainder is
        # Python's %), without a dozen numpy calls on arrays of a few rows (a JSBSim frame is 6 steps)
        north_east = [(self.state[0], self.state[1])] + [self._north_east(la, lo) for _, la, lo in rows]
        self.state = self._current_state(north_east[-1])
        return np.array(north_east)

    def step_model(self, duration_s: float) -> int:
        """Run JSBSim alone (FGFDMExec.run) ``duration_s`` under the held command; returns the JSBSim steps.

        Nothing is read out but the final state (``state``, as after ``advance``).
        """
        steps = max(1, int(round(duration_s * self.params.rate_hz)))
        run = self._run
        for _ in range(steps):
            run()
        lat, lon = self._state_getters[:2]
        self.state = self._current_state(np.array(self._north_east(lat(), lon())))
        return steps

    def _north_east(self, lat_deg, lon_deg):
        """(north_m, east_m) of geodetic degrees about the origin: ``ned_from_geodetic``'s flat earth, per degree."""
        lat0, lon0, k_north, k_east = self._flat_earth
        return (lat_deg - lat0) * k_north, wrap_180(lon_deg - lon0) * k_east

    def _current_state(self, north_east: np.ndarray) -> np.ndarray:
        _, _, psi, vt, phi = self._state_getters
        psi, vt, phi = psi(), vt(), phi()
        prev = self._psi_unwrapped
        self._psi_unwrapped = nearest_angle(psi, prev)
        return np.array([north_east[0], north_east[1], self._psi_unwrapped, fps_to_m_s(vt), phi])

    @property
    def altitude_m(self) -> float:
        """Altitude above mean sea level now, read from JSBSim."""
        return ft_to_m(self._detail_getters[0]())

    def snapshot(self) -> AircraftSnapshot:
        """Everything telemetry needs, read from JSBSim now (through its property nodes, not their names)."""
        phi, theta, psi, p, q, r, vt, v_n, v_e, v_d, throttle = [g() for g in self._snapshot_getters]
        return AircraftSnapshot(
            north_m=float(self.state[0]), east_m=float(self.state[1]), altitude_m=self.altitude_m,
            roll_rad=phi, pitch_rad=theta, yaw_rad=psi % (2.0 * math.pi),
            roll_rate_rad_s=p, pitch_rate_rad_s=q, yaw_rate_rad_s=r, airspeed_m_s=fps_to_m_s(vt),
            velocity_north_m_s=fps_to_m_s(v_n), velocity_east_m_s=fps_to_m_s(v_e), velocity_down_m_s=fps_to_m_s(v_d),
            throttle=throttle,
        )

    def set_gain(self, name: str, value: float) -> None:
        """Change one inner-loop gain (``InnerLoopGains`` field name) in flight."""
        if name not in self.params.airframe.gains.properties_by_field():
            raise KeyError(f"no inner-loop gain {name!r}")
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"gain {name} must be finite and >= 0, got {value!r}")
        self.fdm[f"formation/gains/{name.replace('_', '-')}"] = value

    def gain(self, name: str) -> float:
        """One inner-loop gain (``InnerLoopGains`` field name) as JSBSim holds it now."""
        return self.fdm[f"formation/gains/{name.replace('_', '-')}"]
