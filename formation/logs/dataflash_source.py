"""An ArduPilot DataFlash log (``.bin``) as one ``VehicleSeries``, read with pymavlink's DFReader.

Time is each message's TimeUS (microseconds since the autopilot booted). DFReader applies the
FMT multipliers, so Lat/Lng arrive in degrees; angles are logged in degrees and converted here.

- states: POS (Lat, Lng in deg, Alt in m AMSL) and ATT (Roll, Pitch, Yaw in deg); AHR2 in
  place of either when the log lacks it. Velocity over ground from XKF1 (VN, VE of EKF core 0),
  else GPS (Spd, GCrs in deg) with a 3D fix. Airspeed from ARSP (the first sensor), else CTUN.As;
- commands: roll from ATT.DesRoll (deg), else CTUN.NavRoll; airspeed from TECS.spdem, else
  ARSP airspeed + NTUN.AsErr (m/s);
- modes from MODE.ModeNum (ArduPlane's numbers); armed from STAT.Armed, ARM.ArmState and the
  ARMED / DISARMED events; landed from STAT.isFlying; the firmware (and so the vehicle kind)
  from MSG; home from ORGN; the system id from PARM SYSID_THISMAV (1 if not logged).
"""

from __future__ import annotations

import math
from pathlib import Path

from formation.logs.log_summary import FlightLog, LogError, LogSummary
from formation.logs.vehicle_series import FIXED_WING, ROTORCRAFT, UNKNOWN_VEHICLE, VTOL, VehicleSeries, last_before
from mavlink.dataflash import DataFlashError, open_dataflash
from mavlink.modes import FIXED_WING_AUTO_MODES, mode_name

__all__ = ["DATAFLASH_TYPES", "DATAFLASH_MAGIC", "read_dataflash_log"]

DATAFLASH_MAGIC = b"\xa3\x95\x80"
"""The first three bytes of a DataFlash log: the message header 0xA3 0x95 and the FMT type, 128."""
DATAFLASH_TYPES = ["POS", "ATT", "AHR2", "GPS", "XKF1", "ARSP", "CTUN", "NTUN", "TECS", "MODE", "MSG", "STAT", "ARM",
                   "EV", "ORGN", "PARM"]
"""The message types read (the others are stepped over by DFReader's index, not decoded)."""
_EV_ARMED, _EV_DISARMED = 10, 11
_ORGN_HOME = 1
_GPS_3D_FIX = 3


def _kind(firmware: str, vtol: bool) -> str:
    """The vehicle kind of an ArduPilot firmware banner (``ArduPlane V4.2.3 (55685c43)``)."""
    if "Copter" in firmware or "Heli" in firmware:
        return ROTORCRAFT
    if "Plane" in firmware:
        return VTOL if vtol else FIXED_WING
    return UNKNOWN_VEHICLE


class _Collector:
    """The series of one DataFlash log while its messages are read, and what each kind of message adds."""

    def __init__(self) -> None:
        self.s = VehicleSeries(1)
        self.pos, self.att, self.ahr2_pos, self.ahr2_att = [], [], [], []
        self.xkf_velocity, self.gps_velocity, self.ctun_airspeed = [], [], []
        self.des_roll, self.nav_roll, self.spdem, self.aserr = [], [], [], []
        self.mode_numbers: list = []
        self.firmware = ""
        self.vtol = False
        self.system_id: int | None = None
        self.incomplete = 0

    def add(self, m) -> None:
        """One message, dispatched on its type."""
        handler = getattr(self, "_" + m.get_type().lower(), None)
        if handler is None or not hasattr(m, "TimeUS"):
            return
        try:
            handler(m, m.TimeUS / 1e6)
        except AttributeError:  # a firmware whose message lacks a field read here
            self.incomplete += 1

    def _pos(self, m, t):
        if m.Lat == 0 and m.Lng == 0:
            self.s.no_fix += 1
        else:
            self.pos.append((t, m.Lat, m.Lng, m.Alt))

    def _att(self, m, t):
        self.att.append((t, math.radians(m.Roll), math.radians(m.Pitch), math.radians(m.Yaw)))
        self.des_roll.append((t, math.radians(m.DesRoll)))

    def _ahr2(self, m, t):
        self.ahr2_att.append((t, math.radians(m.Roll), math.radians(m.Pitch), math.radians(m.Yaw)))
        if not (m.Lat == 0 and m.Lng == 0):
            self.ahr2_pos.append((t, m.Lat, m.Lng, m.Alt))

    def _gps(self, m, t):
        if getattr(m, "I", 0) == 0 and m.Status >= _GPS_3D_FIX:
            course = math.radians(m.GCrs)
            self.gps_velocity.append((t, m.Spd * math.cos(course), m.Spd * math.sin(course)))

    def _xkf1(self, m, t):
        if getattr(m, "C", 0) == 0:
            self.xkf_velocity.append((t, m.VN, m.VE))

    def _arsp(self, m, t):
        if getattr(m, "I", 0) == 0:
            self.s.airspeed.append((t, m.Airspeed))

    def _ctun(self, m, t):
        if hasattr(m, "NavRoll"):
            self.nav_roll.append((t, math.radians(m.NavRoll)))
        if hasattr(m, "As"):
            self.ctun_airspeed.append((t, m.As))

    def _ntun(self, m, t):
        if hasattr(m, "AsErr"):
            self.aserr.append((t, m.AsErr))

    def _tecs(self, m, t):
        self.spdem.append((t, m.spdem))

    def _mode(self, m, t):
        self.mode_numbers.append((t, int(m.ModeNum)))

    def _msg(self, m, t):
        text = str(m.Message)
        if not self.firmware and text.startswith("Ardu"):
            self.firmware = text

    def _stat(self, m, t):
        self.s.armed.append((t, bool(m.Armed)))
        self.s.landed.append((t, not m.isFlying))

    def _arm(self, m, t):
        self.s.armed.append((t, bool(m.ArmState)))

    def _ev(self, m, t):
        if m.Id in (_EV_ARMED, _EV_DISARMED):
            self.s.armed.append((t, m.Id == _EV_ARMED))

    def _orgn(self, m, t):
        if m.Type == _ORGN_HOME or self.s.home is None:
            self.s.home = (m.Lat, m.Lng, m.Alt)

    def _parm(self, m, t):
        if m.Name == "SYSID_THISMAV":
            self.system_id = int(m.Value)
        elif m.Name == "Q_ENABLE" and m.Value:
            self.vtol = True

    def finish(self) -> VehicleSeries:
        """The vehicle's series: each state and command from the best message the log has."""
        s = self.s
        s.system_id = self.system_id if self.system_id else 1
        s.kind, s.kind_detail = _kind(self.firmware, self.vtol), self.firmware or "no firmware banner"
        s.position, s.position_source = (self.pos, "POS") if self.pos else (self.ahr2_pos, "AHR2")
        s.attitude = self.att or self.ahr2_att
        s.velocity = self.xkf_velocity or self.gps_velocity
        s.airspeed = s.airspeed or self.ctun_airspeed
        plane = s.kind in (FIXED_WING, VTOL)
        s.modes = [(t, mode_name(n) if plane else f"MODE{n}", plane and n in FIXED_WING_AUTO_MODES)
                   for t, n in self.mode_numbers]
        if self.des_roll and self.att:
            s.roll_command, s.roll_command_source = self.des_roll, "ATT.DesRoll"
        elif self.nav_roll:
            s.roll_command, s.roll_command_source = self.nav_roll, "CTUN.NavRoll"
        if self.spdem:
            s.airspeed_command, s.airspeed_command_source = self.spdem, "TECS.spdem"
        elif self.aserr and s.airspeed:
            s.sort()
            s.airspeed_command = [(t, last_before(s.airspeed, t, 0.0) + e) for t, e in self.aserr]
            s.airspeed_command_source = "ARSP.Airspeed + NTUN.AsErr"
        return s.sort()


def read_dataflash_log(path: Path) -> FlightLog:
    """The vehicle of the DataFlash log ``path`` and the log's summary; LogError if it cannot be read."""
    try:
        with open_dataflash(path) as log:
            collector = _Collector()
            for m in log.messages(DATAFLASH_TYPES):
                collector.add(m)
            counts, size, used = log.counts(), log.size_bytes(), log.indexed_bytes()
    except DataFlashError as exc:
        raise LogError(str(exc)) from None
    data = sum(n for name, n in counts.items() if name not in ("FMT", "FMTU", "UNIT", "MULT"))
    if data == 0:
        raise LogError(f"{path}: no DataFlash message in it ({size} bytes)")
    skipped = [f"{size - used} bytes that were no message"] if used < size else []
    if collector.incomplete:
        skipped.append(f"{collector.incomplete} messages without the fields read")
    series = collector.finish()
    summary = LogSummary(str(path), "DataFlash", messages=sum(counts.values()), kinds=len(counts),
                         detail=series.kind_detail, skipped=skipped,
                         systems=f"{series.system_id} ({'SYSID_THISMAV' if collector.system_id else 'no SYSID_THISMAV: 1'})",
                         counts={"messages": counts, "skipped_bytes": size - used})
    vehicles = {series.system_id: series} if series.position or series.attitude else {}
    return FlightLog(vehicles, summary)
