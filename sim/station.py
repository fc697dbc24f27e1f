"""A minimal ground station for the simulator's own tests and benchmark.

Plain pymavlink (mavutil for the socket, the generated dialect for messages),
kept deliberately small: it is not the project's bridge and shares no code
with it, so that a bug in one cannot hide a bug in the other.
"""

from __future__ import annotations

import time
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .items import MissionItem
from .missions import item_message
from .signing import unix_to_ticks


class Station:
    """A minimal ground station over a real pymavlink connection.

    Uploads answer requests and, like a real station, send their last message
    again when the vehicle goes quiet, so they also work over a lossy link.
    Failures raise AssertionError, as the tests that use it expect.
    """

    def __init__(self, url: str, sysid: int = 255, compid: int = 190, key: bytes | None = None) -> None:
        self.sysid, self.compid = sysid, compid
        conn = mavutil.mavlink_connection(
            url, source_system=sysid, source_component=compid, dialect="ardupilotmega", autoreconnect=False
        )
        # MAVLink 2 whatever the environment said when pymavlink was imported.
        conn.mav = mavlink.MAVLink(conn, srcSystem=sysid, srcComponent=compid)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        conn.first_byte = False
        if key is not None:
            conn.mav.signing.secret_key = key
            conn.mav.signing.sign_outgoing = True
            conn.mav.signing.link_id = 1
            conn.mav.signing.timestamp = unix_to_ticks(time.time())
        self.conn = conn

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Station:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, msg: Any) -> None:
        self.conn.mav.send(msg)

    def hello(self) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    def request_streams(self, rate_hz: int = 4, target: int = 1) -> None:
        """Ask for telemetry as a ground station does: ArduPilot sends none until asked
        (REQUEST_DATA_STREAM for all streams, and EXTENDED_SYS_STATE by its interval)."""
        self.send(mavlink.MAVLink_request_data_stream_message(target, 1, mavlink.MAV_DATA_STREAM_ALL, rate_hz, 1))
        self.send(
            mavlink.MAVLink_command_long_message(
                target,
                1,
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                1e6 / rate_hz,
                0,
                0,
                0,
                0,
                0,
            )
        )

    def recv(self, types: str | list[str], timeout: float = 5.0, sysid: int | None = None, cond: Any = None) -> Any:
        end = time.monotonic() + timeout
        names = [types] if isinstance(types, str) else types
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {names} within {timeout} s")
            msg = self.conn.recv_match(type=names, blocking=True, timeout=min(left, 0.25))
            if msg is None:
                continue
            if sysid is not None and msg.get_srcSystem() != sysid:
                continue
            if cond is None or cond(msg):
                return msg

    def maybe(self, types: str | list[str], timeout: float) -> Any:
        try:
            return self.recv(types, timeout)
        except AssertionError:
            return None

    def drain(self) -> None:
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def upload(
        self, items: list[MissionItem], mission_type: int = 0, target: int = 1, timeout: float = 10.0, resend_s: float = 0.6
    ) -> Any:
        count = mavlink.MAVLink_mission_count_message(target, 1, len(items), mission_type)
        last = count
        self.send(count)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.maybe(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], resend_s)
            if msg is None:
                self.send(last)  # the vehicle went quiet: something was lost
                continue
            if msg.get_srcSystem() != target or msg.mission_type != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # ArduPilot's answer to a duplicate item: the upload goes on
                return msg
            last = item_message(items[msg.seq], target, 1)
            self.send(last)
        raise AssertionError("upload did not finish")

    def download(self, mission_type: int = 0, target: int = 1, timeout: float = 10.0) -> list[MissionItem]:
        end = time.monotonic() + timeout
        req_list = mavlink.MAVLink_mission_request_list_message(target, 1, mission_type)
        self.send(req_list)
        count = None
        while count is None and time.monotonic() < end:
            count = self.maybe("MISSION_COUNT", 0.3)
            if count is None or count.get_srcSystem() != target:
                count = None
                self.send(req_list)
        assert count is not None, "no MISSION_COUNT"
        items: list[MissionItem] = []
        while len(items) < count.count and time.monotonic() < end:
            seq = len(items)
            self.send(mavlink.MAVLink_mission_request_int_message(target, 1, seq, mission_type))
            msg = self.maybe("MISSION_ITEM_INT", 0.3)
            if msg is not None and msg.seq == seq and msg.get_srcSystem() == target:
                items.append(MissionItem.from_message(msg))
        self.send(mavlink.MAVLink_mission_ack_message(target, 1, 0, mission_type))
        assert len(items) == count.count, "download did not finish"
        return items

    def command(self, command: int, *params: float, target: int = 1, confirmation: int = 0, timeout: float = 5.0) -> Any:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(target, 1, command, confirmation, *p))
        return self.recv("COMMAND_ACK", timeout, sysid=target, cond=lambda m: m.command == command)
