"""SimulatorConfig: everything a simulator run is made of, checked once."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from .faults import FaultProfile
from .firmware import profile
from .geo import LocalFrame
from .items import Firmware, VehicleType
from .link import Endpoint, parse_endpoint
from .params import FrozenParams, checked_params
from .signing import KEY_BYTES

DEFAULT_HOME = (-35.363262, 149.165237, 584.0)  # lat deg, lon deg, alt m AMSL
VEHICLE_SPACING_M = 5.0  # vehicles sharing one home start this far apart, eastward, like multi-SITL


@dataclass(frozen=True)
class SimulatorConfig:
    """What to simulate and where to listen. Errors are ValueErrors stating the valid range."""

    listen: str = "udpin:127.0.0.1:14550"
    sysid: int = 1
    vehicles: int = 1
    vehicle_type: VehicleType | str = VehicleType.COPTER
    firmware: Firmware | str = Firmware.ARDUPILOT
    home: tuple[float, float, float] = DEFAULT_HOME
    # One home per vehicle, in sysid order (a fleet spread over a town); empty: every
    # vehicle starts at ``home``, each further one VEHICLE_SPACING_M east of the last.
    homes: tuple[tuple[float, float, float], ...] = ()
    # With homes: each vehicle's heading at home (a plane's runway); empty: home_heading_deg for all.
    home_headings_deg: tuple[float, ...] = ()
    # Which way the vehicle faces at home (compass degrees): a plane's runway, as
    # the heading in ArduPilot SITL's --home.
    home_heading_deg: float = 0.0
    speedup: float = 1.0
    max_items: int = 650
    signing_key: bytes | None = None
    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 0.0
    baud: int | None = None
    seed: int | None = None
    allow_remote: bool = False
    # Simulated seconds after boot before the simulated EKF and GPS are ready: arming is
    # refused until then with the firmware's COMMAND_ACK and STATUSTEXT (ArduPilot SITL
    # took 23 s; this default keeps a flight at 50x under a wall second of waiting).
    ready_after_s: float = 8.0
    # A UDP client not heard from for this long (wall seconds) gets no more telemetry.
    client_timeout_s: float = 30.0
    physics_step_s: float = 0.02
    # Telemetry streams are timed in simulated time; none goes out faster than this
    # (wall time), so a fast clock does not flood the link.
    telemetry_max_hz: float = 10.0
    # Parameter values over the firmware's defaults, NAME -> value (e.g. {"WP_SPD": 5.0}),
    # for every vehicle; names and ranges per firmware and airframe (sim/firmware). Stored
    # as a FrozenParams (an immutable mapping); the vehicle boots with them, as SITL with
    # a defaults file, and PARAM_SET can change them later.
    params: Mapping[str, float] = FrozenParams()
    endpoint: Endpoint = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "vehicle_type", VehicleType(self.vehicle_type))
        except ValueError:
            raise ValueError(
                f"vehicle_type must be one of {', '.join(t.value for t in VehicleType)}, got {self.vehicle_type!r}"
            ) from None
        try:
            object.__setattr__(self, "firmware", Firmware(self.firmware))
        except ValueError:
            raise ValueError(f"firmware must be one of {', '.join(f.value for f in Firmware)}, got {self.firmware!r}") from None
        endpoint = parse_endpoint(self.listen)
        if not endpoint.loopback and not self.allow_remote:
            raise ValueError(
                f"listen address {self.listen!r} is not loopback: pass allow_remote (--allow-remote) to listen on it"
            )
        object.__setattr__(self, "endpoint", endpoint)
        if not 1 <= self.sysid <= 255:
            raise ValueError(f"1 <= sysid <= 255, got {self.sysid}")
        if not 1 <= self.vehicles <= 256 - self.sysid:
            raise ValueError(f"1 <= vehicles <= {256 - self.sysid} (system ids end at 255), got {self.vehicles}")
        object.__setattr__(self, "home", _checked_home(self.home, "home"))
        if self.homes:
            homes = tuple(_checked_home(h, f"homes[{i}] (sysid {self.sysid + i})") for i, h in enumerate(self.homes))
            if len(homes) != self.vehicles:
                raise ValueError(f"{len(homes)} homes for {self.vehicles} vehicles: give one home per vehicle, or none")
            if self.home != DEFAULT_HOME and self.home != homes[0]:
                raise ValueError("give home (every vehicle near one place) or homes (one per vehicle), not both")
            object.__setattr__(self, "homes", homes)
            object.__setattr__(self, "home", homes[0])
        headings = tuple(float(h) for h in self.home_headings_deg)
        if headings and len(headings) != len(self.homes):
            raise ValueError(f"{len(headings)} home_headings_deg for {len(self.homes)} homes: give one per home, or none")
        object.__setattr__(self, "home_headings_deg", headings)
        for heading in (self.home_heading_deg, *headings):
            if not (math.isfinite(heading) and 0.0 <= heading < 360.0):
                raise ValueError(f"0 <= home_heading_deg < 360, got {heading}")
        if not (math.isfinite(self.speedup) and 0.01 <= self.speedup <= 10000.0):
            raise ValueError(f"0.01 <= speedup <= 10000, got {self.speedup}")
        if not 1 <= self.max_items <= 65535:
            raise ValueError(f"1 <= max_items <= 65535, got {self.max_items}")
        if self.signing_key is not None and len(self.signing_key) != KEY_BYTES:
            raise ValueError(f"signing_key must be {KEY_BYTES} bytes, got {len(self.signing_key)}")
        if not (math.isfinite(self.ready_after_s) and 0.0 <= self.ready_after_s <= 3600.0):
            raise ValueError(f"0 <= ready_after_s <= 3600, got {self.ready_after_s}")
        if self.client_timeout_s <= 0:
            raise ValueError(f"client_timeout_s > 0, got {self.client_timeout_s}")
        if not 0.1 <= self.telemetry_max_hz <= 1000.0:
            raise ValueError(f"0.1 <= telemetry_max_hz <= 1000, got {self.telemetry_max_hz}")
        if not 0.001 <= self.physics_step_s <= 0.1:
            raise ValueError(f"0.001 <= physics_step_s <= 0.1, got {self.physics_step_s}")
        self.faults  # noqa: B018 - validates the fault options
        flavour = profile(self.firmware, self.vehicle_type)
        if not isinstance(self.params, Mapping):
            raise ValueError(f"params is a mapping NAME -> value, got {self.params!r}")
        reserved = {flavour.sysid_param: "sysid"} if flavour.sysid_param else {}
        who = f"{self.firmware.value} {self.vehicle_type.value}"
        object.__setattr__(self, "params", checked_params(flavour.params, self.params, who, reserved))

    @property
    def faults(self) -> FaultProfile:
        return FaultProfile(self.drop, self.duplicate, self.reorder, self.delay_ms, self.baud)

    @property
    def sysids(self) -> range:
        return range(self.sysid, self.sysid + self.vehicles)

    def vehicle_headings_deg(self) -> dict[int, float]:
        """sysid -> which way that vehicle faces at home."""
        headings = self.home_headings_deg or (self.home_heading_deg,) * self.vehicles
        return dict(zip(self.sysids, headings))

    def vehicle_homes(self) -> dict[int, tuple[float, float, float]]:
        """sysid -> that vehicle's home: ``homes`` in order, else spaced east of ``home``."""
        if self.homes:
            return dict(zip(self.sysids, self.homes))
        lat0, lon0, alt0 = self.home
        origin = LocalFrame(lat0, lon0, alt0)
        spaced = {}
        for i, sysid in enumerate(self.sysids):
            lat, lon = origin.ne2geodetic(0.0, i * VEHICLE_SPACING_M)
            spaced[sysid] = (lat, lon, alt0)
        return spaced


def _checked_home(home, name: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in home)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is (lat_deg, lon_deg, alt_m), got {home!r}") from None
    if not -90.0 <= lat <= 90.0:
        raise ValueError(f"-90 <= {name} latitude <= 90, got {lat}")
    if not -180.0 <= lon <= 180.0:
        raise ValueError(f"-180 <= {name} longitude <= 180, got {lon}")
    if not -1000.0 <= alt <= 10000.0:
        raise ValueError(f"-1000 <= {name} altitude <= 10000 m, got {alt}")
    return lat, lon, alt
