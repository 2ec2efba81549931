"""An ArduPilot DataFlash log (``.bin``) as one ``VehicleSeries``, read with pymavlink's DFReader.

Time is each message's TimeUS (microseconds since the autopilot booted). The columns of each
type are decoded at once with numpy from DFReader's index (``dataflash_columns``), scaled as DFReader
scales them, so Lat/Lng arrive in degrees; angles are logged in degrees and converted here.

- states: POS (Lat, Lng in deg, Alt in m AMSL) and ATT (Roll, Pitch, Yaw in deg); AHR2 in
  place of either when the log lacks it, and GPS (3D fix) in place of both for positions.
  Velocity over ground from XKF1 (VN, VE of EKF core 0), else GPS (Spd, GCrs in deg) with a
  3D fix. Airspeed from ARSP (the first sensor), else CTUN.As;
- commands: roll from ATT.DesRoll (deg), else CTUN.NavRoll; airspeed from TECS.spdem, else
  ARSP airspeed + NTUN.AsErr (m/s);
- modes from MODE.ModeNum (ArduPlane's numbers); armed from STAT.Armed, ARM.ArmState and the
  ARMED / DISARMED events; landed from STAT.isFlying; the firmware (and so the vehicle kind)
  from MSG; home from ORGN; the system id from PARM SYSID_THISMAV (1 if not logged).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from formation.logs.dataflash_columns import columns
from formation.logs.log_summary import FlightLog, LogError, LogSummary
from formation.logs.vehicle_series import FIXED_WING, ROTORCRAFT, UNKNOWN_VEHICLE, VTOL, VehicleSeries, finite_rows
from mavlink.dataflash import DataFlashError, open_dataflash
from mavlink.modes import FIXED_WING_AUTO_MODES, mode_name

__all__ = ["DATAFLASH_TYPES", "DATAFLASH_MAGIC", "read_dataflash_log"]

DATAFLASH_MAGIC = b"\xa3\x95\x80"
"""The first three bytes of a DataFlash log: the message header 0xA3 0x95 and the FMT type, 128."""
DATAFLASH_TYPES = ["POS", "ATT", "AHR2", "GPS", "XKF1", "ARSP", "CTUN", "NTUN", "TECS", "MODE", "MSG", "STAT", "ARM",
                   "EV", "ORGN", "PARM"]
"""The message types read (the others are stepped over by DFReader's index, not decoded)."""
_NUMERIC_TYPES = [t for t in DATAFLASH_TYPES if t not in ("MSG", "PARM")]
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


def _table(log, name: str) -> dict[str, np.ndarray] | None:
    """The messages ``name`` as columns: numpy-decoded from the index, else (an odd FMT) message by message."""
    table = columns(log, name)
    if table is not None or name not in log.counts():
        return table
    rows = [m.to_dict() for m in log.messages([name])]
    return {key: np.array([r.get(key, np.nan) for r in rows]) for key in (rows[0] if rows else {}) if key != "mavpackettype"}


def _first_instance(table: dict, field: str) -> dict:
    """The rows of ``table`` of instance (or EKF core) 0 when it has the ``field``, else all."""
    if field not in table:
        return table
    keep = table[field] == 0
    return {k: v[keep] for k, v in table.items()}


class _Tables:
    """The tables of one DataFlash log (messages by type, as columns), and what each gives the series."""

    def __init__(self, log) -> None:
        self.t = {name: _table(log, name) for name in _NUMERIC_TYPES}
        self.firmware = ""
        self.system_id: int | None = None
        self.vtol = False
        for m in log.messages(["MSG", "PARM"]):
            if m.get_type() == "MSG" and not self.firmware and str(m.Message).startswith("Ardu"):
                self.firmware = str(m.Message)
            elif m.get_type() == "PARM" and m.Name == "SYSID_THISMAV":
                self.system_id = int(m.Value)
            elif m.get_type() == "PARM" and m.Name == "Q_ENABLE" and m.Value:
                self.vtol = True

    def get(self, name: str, *fields: str) -> dict | None:
        """The table ``name`` if it has every one of ``fields`` (None otherwise)."""
        table = self.t.get(name)
        return table if table is not None and all(f in table for f in fields) else None

    def positions(self, s: VehicleSeries) -> None:
        """POS, else AHR2, else GPS (first receiver, 3D fix): positions with a fix (lat = lng = 0 counted, left out)."""
        for name in ("POS", "AHR2", "GPS"):
            table = self.get(name, "TimeUS", "Lat", "Lng", "Alt")
            if table is None:
                continue
            if name == "GPS":
                table = _first_instance(table, "I")
                table = {k: v[table["Status"] >= _GPS_3D_FIX] for k, v in table.items()} if "Status" in table else table
            fixed = ~((table["Lat"] == 0) & (table["Lng"] == 0))
            s.no_fix += int((~fixed).sum())
            s.position = finite_rows(table["TimeUS"][fixed] / 1e6, table["Lat"][fixed], table["Lng"][fixed],
                               table["Alt"][fixed])
            s.position_source = name
            return

    def velocities(self, s: VehicleSeries) -> None:
        """XKF1 (EKF core 0) VN, VE, else GPS (first receiver, 3D fix) Spd along GCrs."""
        xkf = self.get("XKF1", "TimeUS", "VN", "VE")
        if xkf is not None:
            xkf = _first_instance(xkf, "C")
            s.velocity = finite_rows(xkf["TimeUS"] / 1e6, xkf["VN"], xkf["VE"])
            return
        gps = self.get("GPS", "TimeUS", "Status", "Spd", "GCrs")
        if gps is not None:
            gps = _first_instance(gps, "I")
            fix = gps["Status"] >= _GPS_3D_FIX
            course = np.radians(gps["GCrs"][fix].astype(float))
            speed = gps["Spd"][fix].astype(float)
            s.velocity = finite_rows(gps["TimeUS"][fix] / 1e6, speed * np.cos(course), speed * np.sin(course))

    def attitudes(self, s: VehicleSeries) -> None:
        """ATT, else AHR2 (deg to rad); the roll command ATT.DesRoll, else CTUN.NavRoll."""
        for name in ("ATT", "AHR2"):
            table = self.get(name, "TimeUS", "Roll", "Pitch", "Yaw")
            if table is not None:
                t = table["TimeUS"] / 1e6
                s.attitude = finite_rows(t, *(np.radians(table[f].astype(float)) for f in ("Roll", "Pitch", "Yaw")))
                if name == "ATT" and "DesRoll" in table:
                    s.roll_command = finite_rows(t, np.radians(table["DesRoll"].astype(float)))
                    s.roll_command_source = "ATT.DesRoll"
                break
        ctun = self.get("CTUN", "TimeUS", "NavRoll")
        if not s.roll_command and ctun is not None:
            s.roll_command = finite_rows(ctun["TimeUS"] / 1e6, np.radians(ctun["NavRoll"].astype(float)))
            s.roll_command_source = "CTUN.NavRoll"

    def airspeeds(self, s: VehicleSeries) -> None:
        """ARSP (first sensor), else CTUN.As; the command TECS.spdem, else the airspeed plus NTUN.AsErr."""
        arsp = self.get("ARSP", "TimeUS", "Airspeed")
        ctun = self.get("CTUN", "TimeUS", "As")
        if arsp is not None:
            arsp = _first_instance(arsp, "I")
            s.airspeed = finite_rows(arsp["TimeUS"] / 1e6, arsp["Airspeed"])
        elif ctun is not None:
            s.airspeed = finite_rows(ctun["TimeUS"] / 1e6, ctun["As"])
        tecs, ntun = self.get("TECS", "TimeUS", "spdem"), self.get("NTUN", "TimeUS", "AsErr")
        if tecs is not None:
            s.airspeed_command, s.airspeed_command_source = finite_rows(tecs["TimeUS"] / 1e6, tecs["spdem"]), "TECS.spdem"
        elif ntun is not None and s.airspeed:
            t = ntun["TimeUS"] / 1e6
            flown = np.asarray(s.airspeed)
            s.airspeed_command = finite_rows(t, np.interp(t, flown[:, 0], flown[:, 1]) + ntun["AsErr"])
            s.airspeed_command_source = "ARSP.Airspeed + NTUN.AsErr"

    def states(self, s: VehicleSeries) -> None:
        """Modes (MODE.ModeNum), armed (STAT.Armed, ARM.ArmState, the ARMED / DISARMED events), landed (STAT.isFlying),
        home (ORGN, the home before the EKF origin)."""
        plane = s.kind in (FIXED_WING, VTOL)
        mode = self.get("MODE", "TimeUS", "ModeNum")
        if mode is not None:
            s.modes = [(t / 1e6, mode_name(n) if plane else f"MODE{n}", plane and n in FIXED_WING_AUTO_MODES)
                       for t, n in zip(mode["TimeUS"].tolist(), mode["ModeNum"].astype(int).tolist())]
        stat = self.get("STAT", "TimeUS", "Armed", "isFlying")
        if stat is not None:
            t = (stat["TimeUS"] / 1e6).tolist()
            s.armed += list(zip(t, (stat["Armed"] != 0).tolist()))
            s.landed = list(zip(t, (stat["isFlying"] == 0).tolist()))
        arm = self.get("ARM", "TimeUS", "ArmState")
        if arm is not None:
            s.armed += list(zip((arm["TimeUS"] / 1e6).tolist(), (arm["ArmState"] != 0).tolist()))
        ev = self.get("EV", "TimeUS", "Id")
        if ev is not None:
            events = np.isin(ev["Id"], (_EV_ARMED, _EV_DISARMED))
            s.armed += list(zip((ev["TimeUS"][events] / 1e6).tolist(), (ev["Id"][events] == _EV_ARMED).tolist()))
        orgn = self.get("ORGN", "Type", "Lat", "Lng", "Alt")
        if orgn is not None and len(orgn["Type"]):
            k = int(np.flatnonzero(orgn["Type"] == _ORGN_HOME)[-1]) if (orgn["Type"] == _ORGN_HOME).any() else 0
            s.home = (float(orgn["Lat"][k]), float(orgn["Lng"][k]), float(orgn["Alt"][k]))

    def series(self) -> VehicleSeries:
        """The vehicle's series: each state and command from the best message the log has."""
        s = VehicleSeries(self.system_id or 1)
        s.kind, s.kind_detail = _kind(self.firmware, self.vtol), self.firmware or "no firmware banner"
        self.positions(s)
        self.velocities(s)
        self.attitudes(s)
        self.airspeeds(s)
        self.states(s)
        return s.sort()


def read_dataflash_log(path: Path) -> FlightLog:
    """The vehicle of the DataFlash log ``path`` and the log's summary; LogError if it cannot be read."""
    try:
        with open_dataflash(path) as log:
            tables = _Tables(log)
            counts, size, used = log.counts(), log.size_bytes(), log.indexed_bytes()
    except DataFlashError as exc:
        raise LogError(str(exc)) from None
    except (KeyError, ValueError, IndexError, TypeError) as exc:  # a damaged FMT: columns that do not decode
        raise LogError(f"{path}: DataFlash formats damaged ({type(exc).__name__}: {exc})") from None
    data = sum(n for name, n in counts.items() if name not in ("FMT", "FMTU", "UNIT", "MULT"))
    if data == 0:
        raise LogError(f"{path}: no DataFlash message in it ({size} bytes)")
    skipped = [f"{size - used} bytes that were no message"] if used < size else []
    series = tables.series()
    summary = LogSummary(str(path), "DataFlash", messages=sum(counts.values()), kinds=len(counts),
                         detail=series.kind_detail, skipped=skipped,
                         systems=f"{series.system_id} ({'SYSID_THISMAV' if tables.system_id else 'no SYSID_THISMAV: 1'})",
                         counts={"messages": counts, "skipped_bytes": size - used})
    vehicles = {series.system_id: series} if series.position or series.attitude else {}
    return FlightLog(vehicles, summary)
