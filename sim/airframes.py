"""The JSBSim aircraft the project supports, with the envelope and inner-loop gains of each.

An ``Airframe`` names a model shipped with the PyPI ``jsbsim`` package, the envelope inside
which the project's inner loop (``sim/systems/formation_inner_loop.xml``) was tuned and
measured, and its gains. ``check_flyable`` refuses a scenario outside that envelope before
anything flies, naming the aircraft and the limit.

Measured figures behind these numbers are in the README ("JSBSim airframes").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from types import MappingProxyType

__all__ = ["InnerLoopGains", "Airframe", "AirframeError", "AIRFRAMES", "DEFAULT_AIRFRAME", "get_airframe"]


class AirframeError(ValueError):
    """An aircraft that does not exist, or a flight it cannot make; one line for the user."""


@dataclass(frozen=True)
class InnerLoopGains:
    """The gains of formation_inner_loop.xml (property formation/gains/<name with dashes>)."""

    roll_shaping_s: float = 0.35
    roll_kp: float = 2.0
    roll_ki: float = 0.5
    roll_rate_kd: float = 0.3
    beta_kp: float = 30.0
    yaw_rate_kd: float = 0.2
    altitude_kp: float = 0.1
    climb_rate_kp: float = 0.02
    climb_rate_ki: float = 0.005
    pitch_rate_kd: float = 1.0
    bank_lift_ff: float = 0.0
    airspeed_shaping_s: float = 1.5
    airspeed_kp: float = 0.05
    airspeed_ki: float = 0.01
    speedbrake_kp: float = 0.2

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"InnerLoopGains.{name} must be finite and >= 0, got {value!r}")

    def properties(self) -> dict[str, float]:
        """JSBSim property name -> value."""
        return {f"formation/gains/{name.replace('_', '-')}": value for name, value in asdict(self).items()}

    def properties_by_field(self) -> dict[str, float]:
        """Field name -> value."""
        return asdict(self)


@dataclass(frozen=True)
class Airframe:
    """A supported JSBSim aircraft: its model, the envelope the inner loop was tuned in, and its gains."""

    model: str
    """JSBSim model name, as spelled in the package's aircraft directory."""
    description: str
    airspeed_min_m_s: float
    """Lowest true airspeed the inner loop flies (level and 30 deg banked) at altitude."""
    airspeed_max_m_s: float
    roll_max_deg: float
    altitude_min_m: float
    altitude_max_m: float
    reference_airspeed_m_s: float
    """The gains hold at this airspeed; surface gains scale with 1/dynamic pressure about it."""
    piston: bool = False
    """Piston engine: magnetos on and mixture rich before trim."""
    gains: InnerLoopGains = field(default_factory=InnerLoopGains)
    climb_rate_max_m_s: float = 15.0

    def __post_init__(self) -> None:
        if not self.airspeed_min_m_s < self.reference_airspeed_m_s < self.airspeed_max_m_s:
            raise ValueError(f"Airframe {self.model}: reference airspeed must lie inside the airspeed envelope")
        if not 0 < self.roll_max_deg < 90:
            raise ValueError(f"Airframe {self.model}: roll_max_deg must be in (0, 90)")
        if not self.altitude_min_m < self.altitude_max_m:
            raise ValueError(f"Airframe {self.model}: altitude_min_m must be below altitude_max_m")

    @property
    def spec(self) -> str:
        """The plant spec naming this aircraft: ``jsbsim:<model>``."""
        return f"jsbsim:{self.model}"

    def check_flyable(self, *, airspeed_min_m_s: float, airspeed_max_m_s: float, roll_max_rad: float,
                      altitude_m: float, what: str) -> None:
        """Raise ``AirframeError`` naming the aircraft and the limit when ``what`` asks for more."""
        def refuse(quantity: str, value: float, limit: str, bound: float, unit: str) -> AirframeError:
            return AirframeError(f"{self.spec} cannot fly {what}: {quantity} {value:g} {unit} is outside "
                                 f"the aircraft's {limit} {bound:g} {unit}")

        if airspeed_min_m_s < self.airspeed_min_m_s:
            raise refuse("airspeed", airspeed_min_m_s, "minimum airspeed", self.airspeed_min_m_s, "m/s")
        if airspeed_max_m_s > self.airspeed_max_m_s:
            raise refuse("airspeed", airspeed_max_m_s, "maximum airspeed", self.airspeed_max_m_s, "m/s")
        roll_deg = math.degrees(roll_max_rad)
        if roll_deg > self.roll_max_deg + 1e-9:
            raise refuse("roll", roll_deg, "roll limit", self.roll_max_deg, "deg")
        if altitude_m < self.altitude_min_m:
            raise refuse("altitude", altitude_m, "minimum altitude", self.altitude_min_m, "m")
        if altitude_m > self.altitude_max_m:
            raise refuse("altitude", altitude_m, "maximum altitude", self.altitude_max_m, "m")


AIRFRAMES: Mapping[str, Airframe] = MappingProxyType({
    a.model: a
    for a in (
        Airframe(
            model="A4",
            description="Douglas A-4 Skyhawk (single J52 turbojet, no fly-by-wire): the default jet",
            airspeed_min_m_s=95.0,
            airspeed_max_m_s=205.0,
            roll_max_deg=35.0,
            altitude_min_m=300.0,
            altitude_max_m=6000.0,
            reference_airspeed_m_s=150.0,
        ),
        Airframe(
            model="f16",
            description="General Dynamics F-16 (afterburning F100, fly-by-wire FCS of its own)",
            airspeed_min_m_s=95.0,
            airspeed_max_m_s=250.0,
            roll_max_deg=35.0,
            altitude_min_m=300.0,
            altitude_max_m=9000.0,
            reference_airspeed_m_s=150.0,
        ),
        Airframe(
            model="c172x",
            description="Cessna 172 (piston, fixed pitch propeller): the light aircraft",
            airspeed_min_m_s=30.0,
            airspeed_max_m_s=58.0,
            roll_max_deg=35.0,
            altitude_min_m=150.0,
            altitude_max_m=3000.0,
            reference_airspeed_m_s=45.0,
            piston=True,
            gains=InnerLoopGains(airspeed_kp=0.2, airspeed_ki=0.005),
            climb_rate_max_m_s=4.0,
        ),
    )
})

DEFAULT_AIRFRAME = "A4"


def get_airframe(model: str | None) -> Airframe:
    """The supported airframe called ``model`` (None: the default jet)."""
    name = DEFAULT_AIRFRAME if model in (None, "") else model
    if name not in AIRFRAMES:
        raise AirframeError(f"unknown aircraft {name!r}: supported JSBSim aircraft are {', '.join(sorted(AIRFRAMES))}")
    return AIRFRAMES[name]
