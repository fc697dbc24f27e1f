"""What flying a mission needs from a vehicle, per firmware: the telemetry the
monitor reads and how to ask for it, how landing shows, the mode to arm in.

A fresh link to ArduPilot carries HEARTBEAT, SYS_STATUS and TIMESYNC only; every
other message waits until a ground station asks. Each row below says how to ask
and how to read the answer; the rows are traceable to the autopilot's source
(ArduPilot libraries/GCS_MAVLink/GCS_Common.cpp and ArduCopter/GCS_Mavlink.cpp)
or to what ArduCopter 4.8.0-dev SITL was seen to send.

- MAV_CMD_SET_MESSAGE_INTERVAL (511) first, one message at a time: the
  COMMAND_ACK does not say which message it answers, so requests cannot overlap.
  ArduPilot answers ACCEPTED, or refuses a message it has no ap_message for
  (STATUSTEXT, an unknown id): SITL answered DENIED and said "No ap_message for
  mavlink id (N)"; GCS_Common.cpp's set_message_interval may also say FAILED.
- REQUEST_DATA_STREAM (66) for the streams that hold a message the interval
  command was refused for, or for all of them when the vehicle never answers the
  command. It has no acknowledgement.
- Asked for nothing: STATUSTEXT and MISSION_ITEM_REACHED, which ArduPilot sends
  on the event. Asking for MISSION_ITEM_REACHED at an interval makes SITL repeat
  the last reached item (65535 before any) at that rate.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.mission.items import Firmware


@dataclass(frozen=True)
class IntervalRequest:
    message_id: int
    interval_s: float
    data_stream: int | None  # the REQUEST_DATA_STREAM stream that also carries it, if any

    @property
    def name(self) -> str:
        return mavlink.mavlink_map[self.message_id].msgname


@dataclass(frozen=True)
class TelemetryProfile:
    """How to get a flight's telemetry from one firmware, and how to read its landing."""

    name: str
    intervals: tuple[IntervalRequest, ...]
    #: The vehicle answers REQUEST_DATA_STREAM (PX4 does not implement it).
    data_streams: bool
    #: HEARTBEAT.system_status STANDBY means "on the ground" even while armed
    #: (ArduCopter: ap.land_complete ? STANDBY : ACTIVE; ArduPlane: STANDBY unless
    #: flying). Elsewhere STANDBY only means disarmed, which is not a landing.
    standby_means_on_ground: bool
    #: MISSION_CURRENT.total leaves out home, so that the last item has seq == total
    #: (as the MAVLink spec says; ArduPilot keeps home at seq 0 and sends count - 1).
    total_excludes_home: bool
    #: The flight mode to arm in, when the vehicle's current mode would arm too early.
    #: ArduCopter arms in STABILIZE before its EKF has a position, then refuses AUTO
    #: (MISSION_START: FAILED); armed in GUIDED its arming checks wait for the
    #: position ("Arm: Need Position Estimate"), seen on SITL.
    arm_mode: str | None = None
    #: How long after its boot (its own clock) the vehicle takes uploads: SITL
    #: answered NO_SPACE to every MISSION_COUNT in its first ~2 s, before its
    #: mission storage was set up.
    ready_after_boot_s: float = 0.0

    def data_stream_rates_hz(self, refused: set[int]) -> dict[int, float]:
        """REQUEST_DATA_STREAM streams (id -> rate) for the refused message ids."""
        rates: dict[int, float] = {}
        for row in self.intervals:
            if row.message_id in refused and row.data_stream is not None:
                rates[row.data_stream] = max(rates.get(row.data_stream, 0.0), 1.0 / row.interval_s)
        return rates


_S = mavlink
# The messages the monitor reads. Intervals are the vehicle's time (SITL runs them
# on its simulated clock). 4 Hz positions: 2.5 m apart at 10 m/s, a quarter of a
# bundled mission's cell.
_MONITOR = (
    IntervalRequest(_S.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0.25, _S.MAV_DATA_STREAM_POSITION),
    IntervalRequest(_S.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 0.5, None),  # in no ArduCopter stream
    IntervalRequest(_S.MAVLINK_MSG_ID_MISSION_CURRENT, 1.0, _S.MAV_DATA_STREAM_EXTENDED_STATUS),
    IntervalRequest(_S.MAVLINK_MSG_ID_SYS_STATUS, 1.0, _S.MAV_DATA_STREAM_EXTENDED_STATUS),
    IntervalRequest(_S.MAVLINK_MSG_ID_FENCE_STATUS, 1.0, _S.MAV_DATA_STREAM_EXTENDED_STATUS),
)

PROFILES: dict[Firmware, TelemetryProfile] = {
    Firmware.ARDUPILOT: TelemetryProfile(
        name="ArduPilot",
        intervals=_MONITOR,
        data_streams=True,
        standby_means_on_ground=True,
        total_excludes_home=True,
        arm_mode="GUIDED",
        ready_after_boot_s=5.0,
    ),
    Firmware.PX4: TelemetryProfile(
        name="PX4",
        intervals=_MONITOR,
        data_streams=False,
        standby_means_on_ground=False,
        total_excludes_home=False,
    ),
}


def telemetry_profile_for(firmware: Firmware) -> TelemetryProfile:
    return PROFILES[firmware]
