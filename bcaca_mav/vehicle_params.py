"""Which of a vehicle's parameters shape its flight, and the kinematics they give.

One table per firmware and vehicle type: the parameter, its unit on the
vehicle, and the mission-file key (bcaca_mav.vehicle's field) it stands for.
The order of authority (DESIGN.md): what the mission file pins, then what the
vehicle reports, then the firmware's defaults. Rows without a key are read and
shown (they decide a rule, such as RTL_AUTOLAND, or what an RTL does) but
change no kinematics.

Sources: ArduCopter's AC_WPNav (WP_SPD, WP_ACC, WP_RADIUS_M, WP_SPD_UP/DN in m
and m/s since 4.7; WPNAV_SPEED, WPNAV_ACCEL, WPNAV_RADIUS, WPNAV_SPEED_UP/DN in cm
and cm/s before), ArduCopter Parameters.cpp (RTL_ALT_M, LAND_SPD_MS; RTL_ALT cm,
LAND_SPEED cm/s before); ArduPlane Parameters.cpp and AP_L1_Control (AIRSPEED_CRUISE m/s,
ROLL_LIMIT_DEG, NAVL1_PERIOD s, NAVL1_DAMPING, WP_RADIUS m, WP_LOITER_RAD m,
whose sign is the direction, TKOFF_ALT m, TKOFF_DIST m, RTL_AUTOLAND, RTL_ALTITUDE
m), AP_Landing (LAND_FLARE_ALT m, LAND_FLARE_SEC s), AP_TECS (TECS_CLMB_MAX m/s);
PX4's parameter reference (MPC_XY_CRUISE m/s, MPC_ACC_HOR m/s^2, NAV_ACC_RAD m,
MPC_Z_VEL_MAX_UP/DN m/s, MPC_LAND_SPEED m/s, RTL_RETURN_ALT m, FW_AIRSPD_TRIM m/s,
FW_R_LIM deg, NAV_LOITER_RAD m, FW_T_CLMB_MAX m/s, MIS_TAKEOFF_ALT m). Read
against ArduCopter and ArduPlane SITL 4.8.0-dev: every name answers there, in
these units.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from bcaca_mav.vehicle import CopterKinematics, PlaneKinematics


@dataclass(frozen=True)
class ParamRow:
    """One parameter that shapes the flight: ``scale`` turns the vehicle's unit into
    ``unit``; ``key`` is the mission file's vehicle key it replaces ("" for none)."""

    name: str
    unit: str
    scale: float = 1.0
    key: str = ""
    what: str = ""
    # The same parameter under the names and units of older releases (name, scale).
    older: tuple[tuple[str, float], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name,) + tuple(n for n, _ in self.older)

    def found(self, values: Mapping[str, float]) -> tuple[str, float] | None:
        """(the name the vehicle has, its value in ``unit``), or None."""
        for name, scale in ((self.name, self.scale), *self.older):
            if name in values:
                value = float(values[name]) * scale
                return name, abs(value) if self.key == "loiter_radius_m" else value
        return None



# ArduCopter 4.7 and later name them in SI units (WP_SPD m/s ...; seen on SITL 4.8.0-dev);
# earlier releases as WPNAV_SPEED cm/s ...
_ARDUCOPTER = (
    ParamRow("WP_SPD", "m/s", 1.0, "cruise_speed_m_s", "cruise speed", (("WPNAV_SPEED", 0.01),)),
    ParamRow("WP_ACC", "m/s^2", 1.0, "accel_m_s2", "horizontal acceleration", (("WPNAV_ACCEL", 0.01),)),
    ParamRow("WP_RADIUS_M", "m", 1.0, "waypoint_radius_m", "corner radius at a waypoint", (("WPNAV_RADIUS", 0.01),)),
    ParamRow("WP_SPD_UP", "m/s", 1.0, what="climb speed", older=(("WPNAV_SPEED_UP", 0.01),)),
    ParamRow("WP_SPD_DN", "m/s", 1.0, what="descent speed", older=(("WPNAV_SPEED_DN", 0.01),)),
    ParamRow("RTL_ALT_M", "m", 1.0, what="RTL altitude", older=(("RTL_ALT", 0.01),)),
    ParamRow("LAND_SPD_MS", "m/s", 1.0, what="final landing speed", older=(("LAND_SPEED", 0.01),)),
)
_ARDUPLANE = (
    ParamRow("AIRSPEED_CRUISE", "m/s", 1.0, "cruise_speed_m_s", "cruise airspeed"),
    ParamRow("ROLL_LIMIT_DEG", "deg", 1.0, "bank_limit_deg", "bank limit"),
    ParamRow("NAVL1_PERIOD", "s", 1.0, "l1_period_s", "L1 period"),
    ParamRow("NAVL1_DAMPING", "", 1.0, "l1_damping", "L1 damping"),
    ParamRow("WP_RADIUS", "m", 1.0, "wp_radius_m", "waypoint radius"),
    ParamRow("WP_LOITER_RAD", "m", 1.0, "loiter_radius_m", "loiter radius"),
    ParamRow("TKOFF_ALT", "m", 1.0, "takeoff_alt_m", "takeoff altitude"),
    ParamRow("TKOFF_DIST", "m", 1.0, "takeoff_dist_m", "takeoff distance"),
    ParamRow("TECS_CLMB_MAX", "m/s", 1.0, "climb_rate_m_s", "climb rate"),
    ParamRow("LAND_FLARE_ALT", "m", 1.0, "flare_alt_m", "flare altitude"),
    ParamRow("LAND_FLARE_SEC", "s", 1.0, "flare_sec_s", "flare time"),
    ParamRow("RTL_AUTOLAND", "", what="RTL lands by the mission's landing sequence"),
    ParamRow("RTL_ALTITUDE", "m", what="RTL altitude"),
)
_PX4_COPTER = (
    ParamRow("MPC_XY_CRUISE", "m/s", 1.0, "cruise_speed_m_s", "cruise speed"),
    ParamRow("MPC_ACC_HOR", "m/s^2", 1.0, "accel_m_s2", "horizontal acceleration"),
    ParamRow("NAV_ACC_RAD", "m", 1.0, "waypoint_radius_m", "acceptance radius"),
    ParamRow("MPC_Z_VEL_MAX_UP", "m/s", what="climb speed"),
    ParamRow("MPC_Z_VEL_MAX_DN", "m/s", what="descent speed"),
    ParamRow("MPC_LAND_SPEED", "m/s", what="final landing speed"),
    ParamRow("RTL_RETURN_ALT", "m", what="RTL altitude"),
)
_PX4_PLANE = (
    ParamRow("FW_AIRSPD_TRIM", "m/s", 1.0, "cruise_speed_m_s", "cruise airspeed"),
    ParamRow("FW_R_LIM", "deg", 1.0, "bank_limit_deg", "bank limit"),
    ParamRow("NAV_ACC_RAD", "m", 1.0, "wp_radius_m", "acceptance radius"),
    ParamRow("NAV_LOITER_RAD", "m", 1.0, "loiter_radius_m", "loiter radius"),
    ParamRow("FW_T_CLMB_MAX", "m/s", 1.0, "climb_rate_m_s", "climb rate"),
    ParamRow("MIS_TAKEOFF_ALT", "m", 1.0, "takeoff_alt_m", "takeoff altitude"),
    ParamRow("RTL_RETURN_ALT", "m", what="RTL altitude"),
)
#: (firmware, vehicle type) -> the parameters that shape its flight.
FLIGHT_PARAMS: dict[tuple[str, str], tuple[ParamRow, ...]] = {
    ("ardupilot", "copter"): _ARDUCOPTER,
    ("ardupilot", "plane"): _ARDUPLANE,
    ("px4", "copter"): _PX4_COPTER,
    ("px4", "plane"): _PX4_PLANE,
}
#: Parameters the mission's pre-arm rules read (bcaca_mav.preflight), beside those above.
RULE_PARAMS: dict[str, tuple[str, ...]] = {
    "ardupilot": ("FENCE_ENABLE", "FENCE_TYPE"),
    "px4": ("MIS_TKO_LAND_REQ", "GF_ACTION"),
}


def flight_param_rows(firmware: str, vehicle_type: str) -> tuple[ParamRow, ...]:
    return FLIGHT_PARAMS[(firmware, vehicle_type)]


def names_to_read(firmware: str, vehicle_type: str) -> tuple[str, ...]:
    return tuple(n for r in flight_param_rows(firmware, vehicle_type) for n in r.names) + RULE_PARAMS.get(firmware, ())


@dataclass(frozen=True)
class ParamUse:
    """One flight parameter: the vehicle's value (None: it has none), the mission
    file's (None: no key), whether the file pins it, and the value planned with."""

    row: ParamRow
    vehicle: float | None
    file: float | None
    pinned: bool
    name: str = ""  # the name the vehicle has it under (row.name or an older one)

    @property
    def shown_name(self) -> str:
        return self.name or self.row.name

    @property
    def used(self) -> float | None:
        if self.pinned or self.vehicle is None:
            return self.file
        return self.vehicle

    @property
    def differs(self) -> bool:
        return self.vehicle is not None and self.file is not None and not _close(self.vehicle, self.file)

    def line(self) -> str:
        unit = f" {self.row.unit}" if self.row.unit else ""
        if self.vehicle is None:
            return f"{self.row.name} not on this vehicle" + (f" (kept {self.file:g}{unit})" if self.file is not None else "")
        text = f"{self.shown_name} {self.vehicle:g}{unit}"
        if self.differs:
            whose = "pinned by the mission file, kept" if self.pinned else "the mission file's default was"
            text += f" ({whose} {self.row.key} {self.file:g})"
        return text


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def _file_value(vehicle_config, key: str) -> float | None:
    if not key:
        return None
    if key == "takeoff_alt_m":
        return float(vehicle_config.takeoff_alt_m)
    k = vehicle_config.kinematics
    if key in {f.name for f in fields(k)}:
        return float(getattr(k, key))
    return None


def param_uses(vehicle_config, values: Mapping[str, float]) -> tuple[ParamUse, ...]:
    """Each flight parameter of this firmware and vehicle type, with the vehicle's value
    (``values``: name -> the vehicle's raw value) beside the mission file's."""
    rows = flight_param_rows(vehicle_config.firmware, vehicle_config.vehicle_type)
    pinned = vehicle_config.pinned
    uses = []
    for row in rows:
        found = row.found(values)
        file_value = _file_value(vehicle_config, row.key)
        is_pinned = bool(row.key) and row.key in pinned
        name, value = found if found is not None else ("", None)
        uses.append(ParamUse(row, value, file_value, is_pinned, name))
    return tuple(uses)


def vehicle_config_for(vehicle_config, uses: tuple[ParamUse, ...]):
    """The VehicleConfig with the vehicle's values where the mission file pins none."""
    k = vehicle_config.kinematics
    kin_changes: dict[str, float] = {}
    top_changes: dict[str, float] = {}
    kin_fields = {f.name for f in fields(k)}
    for use in uses:
        if not use.row.key or use.pinned or use.vehicle is None or not use.differs:
            continue
        if use.row.key == "takeoff_alt_m":
            top_changes["takeoff_alt_m"] = use.vehicle
            if isinstance(k, PlaneKinematics):
                kin_changes["takeoff_alt_m"] = use.vehicle
        elif use.row.key in kin_fields:
            kin_changes[use.row.key] = use.vehicle
            if use.row.key == "cruise_speed_m_s" and vehicle_config.cruise_speed_m_s is not None:
                # The mission's DO_CHANGE_SPEED asks for the vehicle's own cruise speed.
                top_changes["cruise_speed_m_s"] = use.vehicle
    if not kin_changes and not top_changes:
        return vehicle_config
    assert isinstance(k, (CopterKinematics, PlaneKinematics))
    return replace(vehicle_config, kinematics=replace(k, **kin_changes), **top_changes)


def culprit_names(uses: tuple[ParamUse, ...]) -> tuple[str, ...]:
    """The parameters that changed what was planned: the vehicle's values that replaced the file's."""
    return tuple(u.shown_name for u in uses if u.differs and not u.pinned and u.row.key)
