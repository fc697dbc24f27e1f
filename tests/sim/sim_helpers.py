"""Ground-station side helpers for the simulator's tests (plain pymavlink, no bcaca_mav)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.items import MissionItem, MissionType, Outgoing, Source
from sim.missions import item_message
from sim.station import Station  # noqa: F401 - the tests' ground station

HOME = (-35.363262, 149.165237, 584.0)
GCS = Source(peer="gcs", sysid=255, compid=190)
OTHER_GCS = Source(peer="other", sysid=254, compid=190)


def item(
    seq: int,
    lat_deg: float = HOME[0],
    lon_deg: float = HOME[1],
    alt_m: float = 20.0,
    command: int = mavlink.MAV_CMD_NAV_WAYPOINT,
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mission_type: int = MissionType.MISSION,
    params: tuple[float, ...] = (0, 0, 0, 0),
    x: int | None = None,
    y: int | None = None,
) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=frame,
        command=command,
        current=0,
        autocontinue=1,
        param1=float(params[0]),
        param2=float(params[1]),
        param3=float(params[2]),
        param4=float(params[3]),
        x=round(lat_deg * 1e7) if x is None else x,
        y=round(lon_deg * 1e7) if y is None else y,
        z=float(alt_m),
        mission_type=int(mission_type),
    )


def square_mission(n: int = 5, side_m: float = 100.0, alt_m: float = 20.0, home_item: bool = True) -> list[MissionItem]:
    """Takeoff, n waypoints around a square, RTL (ArduPilot style: seq 0 is home)."""
    lat0, lon0, _ = HOME
    dlat = side_m / 111_000.0
    dlon = side_m / (111_000.0 * math.cos(math.radians(lat0)))
    corners = [(dlat, 0.0), (dlat, dlon), (0.0, dlon), (0.0, 0.0)]
    items = []
    if home_item:
        items.append(item(0, lat0, lon0, 0.0, frame=mavlink.MAV_FRAME_GLOBAL))
    items.append(item(len(items), 0, 0, alt_m, command=mavlink.MAV_CMD_NAV_TAKEOFF))
    for k in range(n):
        a, b = corners[k % 4]
        items.append(item(len(items), lat0 + a, lon0 + b, alt_m))
    items.append(item(len(items), 0, 0, 0, command=mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mavlink.MAV_FRAME_MISSION))
    return items


def fence_items(
    polygons: Iterable[list[tuple[float, float]]],
    command: int = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    stated: int | None = None,
) -> list[MissionItem]:
    out: list[MissionItem] = []
    for poly in polygons:
        for lat, lon in poly:
            n = len(poly) if stated is None else stated
            out.append(
                item(
                    len(out),
                    lat,
                    lon,
                    0.0,
                    command=command,
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    mission_type=MissionType.FENCE,
                    params=(n, 0, 0, 0),
                )
            )
    return out


def to_msg(it: MissionItem, target: tuple[int, int] = (1, 1)) -> Any:
    return item_message(it, *target)


def count_msg(n: int, mission_type: int = 0, target: tuple[int, int] = (1, 1)) -> Any:
    return mavlink.MAVLink_mission_count_message(target[0], target[1], n, mission_type)


def wire(msg: Any, src: Source = GCS) -> Any:
    """A message as if decoded from the wire: packed by the station, then parsed."""
    mav = mavlink.MAVLink(None, src.sysid, src.compid)
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(mav)))


def of_type(out: list[Outgoing], name: str) -> list[Any]:
    return [o.msg for o in out if o.msg.get_type() == name]


def upload(
    server: Any, items: list[MissionItem], mission_type: int = 0, src: Source = GCS, now: float = 0.0
) -> tuple[Any, list[Outgoing]]:
    """Answer each request in turn; returns the final MISSION_ACK and every output."""
    everything: list[Outgoing] = []
    out = server.receive(wire(count_msg(len(items), mission_type), src), src, now)
    by_seq = {it.seq: it for it in items}
    for _ in range(len(items) + 2):
        everything += out
        acks = of_type(out, "MISSION_ACK")
        if acks:
            return acks[-1], everything
        requests = of_type(out, "MISSION_REQUEST_INT") + of_type(out, "MISSION_REQUEST")
        assert requests, f"no request or ack in {out}"
        seq = requests[-1].seq
        out = server.receive(wire(to_msg(by_seq[seq]), src), src, now)
    raise AssertionError("upload did not finish")


def download(server: Any, mission_type: int = 0, src: Source = GCS, now: float = 0.0, legacy: bool = False) -> list[MissionItem]:
    out = server.receive(wire(mavlink.MAVLink_mission_request_list_message(1, 1, mission_type), src), src, now)
    (count,) = of_type(out, "MISSION_COUNT")
    items = []
    cls = mavlink.MAVLink_mission_request_message if legacy else mavlink.MAVLink_mission_request_int_message
    for seq in range(count.count):
        reply = server.receive(wire(cls(1, 1, seq, mission_type), src), src, now)
        (msg,) = of_type(reply, "MISSION_ITEM_INT")
        items.append(MissionItem.from_message(msg))
    return items
