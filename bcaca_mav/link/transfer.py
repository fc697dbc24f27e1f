"""Mission transfer, ground-station side, as state machines without sockets or clock.

Theory of operation
-------------------
Each operation of the MAVLink mission protocol (mavlink.io, "Mission
Protocol") is one object: :class:`MissionUploader`, :class:`MissionDownloader`,
:class:`MissionClearer` and :class:`SetCurrent`. They never read a socket or a
clock. The caller feeds them what arrives and the time:

    out = machine.start(now)            # messages to send
    out = machine.receive(msg, now)     # a message from the vehicle
    out = machine.poll(now)             # time passed (call at .deadline)
    event = machine.next_event()        # Progress, Done or Failed, or None

and sends every returned message. Messages in and out are pymavlink
``ardupilotmega`` (MAVLink 2) message objects; messages that do not belong to
the transfer (another type, another mission_type) are ignored.

Every state change goes through :data:`TRANSITIONS`, one table: a trigger that
is not in the table for the current state is a :class:`LocalProtocolError`
(start twice, cancel after the end, receive after the end) and leaves the state
as it was. What the vehicle does wrong never raises: it ends the transfer with a
:class:`Failed` event carrying a :class:`MissionTransferError`.

Timing follows the spec unless ``fast_recovery`` (the bridge's default where the
firmware tolerates it, see bcaca_mav.link.firmware.TransferTiming; described below
at _sample_rtt): a message that needs an answer is resent when no
answer came within ``timeout_s`` (1.5 s) or, while items flow, ``item_timeout_s``
(0.25 s). The transfer fails with TIMEOUT after ``retries`` (5) resends without
an answer if nothing at all came from the vehicle while they went out, nor for
``LOST_AFTER_S`` (the caller reports every message of the vehicle with
:meth:`heard`: heartbeats, telemetry); a vehicle that still sends something is
given ``HEARD_RETRY_FACTOR`` times the retries. On a lossy radio six losses in a row
are common enough (0.2 % of exchanges at 20 % loss each way) to end one upload
in twelve; a vehicle that is gone is still given up on within seconds.
During an upload the vehicle asks for each item; we answer every
request for an existing seq, in whatever order, repeated or not. A repeat of the
same request within ``item_timeout_s / 4`` of our answer is taken as a link
duplicate and not answered again (answering it would make a vehicle that
re-requests on out-of-sequence items double every later exchange). A vehicle
that asks again is answering, not silent: it may ask for the same item
``REPEATS_PER_RETRY`` times per retry before the upload gives up on it (a lossy
link loses some answers; a vehicle that keeps its own retry count cancels
first, and one that never takes the item is still stopped).
"""

from __future__ import annotations

import enum
import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import BcacaMavError, MissionTransferError
from bcaca_mav.link.codec import item_to_message, message_to_item
from bcaca_mav.link.results import MissionResult
from bcaca_mav.mission.items import MissionItem, MissionType

log = logging.getLogger(__name__)

# pymavlink 2.4.50's dialect predates the opaque_id extensions (MISSION_COUNT.opaque_id,
# MISSION_ACK.opaque_id, MISSION_CURRENT.mission_id ...); MAVLink 2 appends extensions
# after the base payload and trims trailing zero bytes, so they are read from the raw
# frame: message id -> offset of the first id in the payload, how many uint32 ids.
_OPAQUE_AT = {
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: (5, 1),
    mavlink.MAVLINK_MSG_ID_MISSION_ACK: (4, 1),
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: (6, 3),  # mission_id, fence_id, rally_points_id
}


def opaque_ids(msg) -> tuple[int, ...]:
    """The opaque plan ids a received MISSION_COUNT / MISSION_ACK (one) or MISSION_CURRENT
    (mission, fence, rally) carries; 0 where the vehicle does not fill them (ArduPilot 4.8
    fills none, SITL), () for another message or a MAVLink 1 frame."""
    got = getattr(msg, "opaque_id", None)
    if isinstance(got, int):  # a dialect that knows the field
        return (got,)
    try:
        spec = _OPAQUE_AT.get(msg.get_msgId())
        buf = bytes(msg.get_msgbuf())
    except (AttributeError, TypeError):
        return ()
    if spec is None or len(buf) < 10 or buf[0] != 0xFD:
        return ()
    offset, n = spec
    payload = buf[10 : 10 + buf[1]][offset : offset + 4 * n].ljust(4 * n, b"\0")
    return tuple(int.from_bytes(payload[4 * k : 4 * k + 4], "little") for k in range(n))


def opaque_id(msg) -> int:
    """The one opaque id of a MISSION_COUNT or MISSION_ACK, 0 when absent."""
    ids = opaque_ids(msg)
    return ids[0] if ids else 0

DEFAULT_TIMEOUT_S = 1.5
DEFAULT_ITEM_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 5
MIN_FAST_TIMEOUT_S = 0.01  # the shortest wait fast recovery uses
# Fast recovery's least margin over the smoothed round trip: on a steady link the
# deviation decays to nothing and the scheduling jitter of two processes (a few
# tenths of a millisecond, more under load) would make most waits expire early.
FAST_TIMEOUT_JITTER_S = 0.002
REPEATS_PER_RETRY = 4
# How many times the retries a transfer keeps resending while the vehicle is heard.
HEARD_RETRY_FACTOR = 3
# A vehicle that sent nothing at all for this long (three of its 1 Hz heartbeats) is gone.
# Shorter, a loaded machine or a burst of losses took a live vehicle for a lost one (soak).
LOST_AFTER_S = 3.0


class LocalProtocolError(BcacaMavError, RuntimeError):
    """The caller asked a transfer for something its state does not allow."""


class State(enum.Enum):
    IDLE = "idle"  # built, not started
    AWAIT_REQUEST = "await_request"  # upload: MISSION_COUNT sent, no request yet
    SENDING = "sending"  # upload: answering the vehicle's requests
    AWAIT_ACK = "await_ack"  # upload: every item asked for and sent; clear: CLEAR_ALL sent
    AWAIT_COUNT = "await_count"  # download: MISSION_REQUEST_LIST sent
    RECEIVING = "receiving"  # download: asking for the items one by one
    AWAIT_CURRENT = "await_current"  # set current: MISSION_SET_CURRENT sent
    DONE = "done"
    FAILED = "failed"


class Trigger(enum.Enum):
    UPLOAD = "upload"
    DOWNLOAD = "download"
    CLEAR = "clear"
    SET_CURRENT = "set_current"
    REQUEST = "request"  # the vehicle asked for an item
    ALL_REQUESTED = "all_requested"  # ... and now every item has been asked for
    COUNT = "count"  # the vehicle said how many items it has (> 0)
    ITEM = "item"  # the next item arrived
    LAST = "last"  # the last item arrived, or an empty list was announced
    ACCEPTED = "accepted"  # MISSION_ACK ACCEPTED / MISSION_CURRENT with our seq
    RETRY = "retry"  # timer expired, resend
    FAIL = "fail"  # error ACK, retries exhausted, or the vehicle broke the protocol
    CANCEL = "cancel"  # the caller gave up


_ACTIVE = (
    State.AWAIT_REQUEST,
    State.SENDING,
    State.AWAIT_ACK,
    State.AWAIT_COUNT,
    State.RECEIVING,
    State.AWAIT_CURRENT,
)
_ENDINGS = {Trigger.RETRY: None, Trigger.FAIL: State.FAILED, Trigger.CANCEL: State.FAILED}

#: state -> trigger -> next state. None means "stay in the state".
TRANSITIONS: dict[State, dict[Trigger, State | None]] = {
    State.IDLE: {
        Trigger.UPLOAD: State.AWAIT_REQUEST,
        Trigger.DOWNLOAD: State.AWAIT_COUNT,
        Trigger.CLEAR: State.AWAIT_ACK,
        Trigger.SET_CURRENT: State.AWAIT_CURRENT,
    },
    State.AWAIT_REQUEST: {
        Trigger.REQUEST: State.SENDING,
        Trigger.ALL_REQUESTED: State.AWAIT_ACK,
        Trigger.ACCEPTED: State.DONE,  # only for an empty upload (count 0)
        **_ENDINGS,
    },
    State.SENDING: {
        Trigger.REQUEST: None,
        Trigger.ALL_REQUESTED: State.AWAIT_ACK,
        Trigger.ACCEPTED: State.DONE,  # fast recovery: the last item went out unasked
        **_ENDINGS,
    },
    State.AWAIT_ACK: {
        Trigger.REQUEST: None,  # a repeated request: answered, still waiting
        Trigger.ACCEPTED: State.DONE,
        **_ENDINGS,
    },
    State.AWAIT_COUNT: {
        Trigger.COUNT: State.RECEIVING,
        Trigger.LAST: State.DONE,
        **_ENDINGS,
    },
    State.RECEIVING: {
        Trigger.ITEM: None,
        Trigger.LAST: State.DONE,
        **_ENDINGS,
    },
    State.AWAIT_CURRENT: {
        Trigger.ACCEPTED: State.DONE,
        **_ENDINGS,
    },
    State.DONE: {},
    State.FAILED: {},
}


@dataclass(frozen=True)
class Progress:
    done: int
    total: int


@dataclass(frozen=True)
class Done:
    items: tuple[MissionItem, ...] | None = None  # what a download received
    opaque_id: int = 0  # the vehicle's plan id, 0 when it has none
    # A download told the vehicle's plan id equals the one it already knows: it stopped
    # after MISSION_COUNT, items None (see MissionDownloader's ``known_opaque_id``).
    unchanged: bool = False


@dataclass(frozen=True)
class Failed:
    error: MissionTransferError


Event = Progress | Done | Failed


class _Transfer:
    """What every operation shares: state, events, one resend timer."""

    _start_trigger: Trigger
    _verb: str  # "upload", ...: with the mission type, names the transfer in messages

    def __init__(
        self,
        mission_type: MissionType = MissionType.MISSION,
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool = False,
        rtt: tuple[float, float] | None = None,
        send_ahead: bool = True,
    ) -> None:
        if not timeout_s > 0 or not item_timeout_s > 0:
            raise ValueError("timeout_s and item_timeout_s must be > 0")
        if retries < 0:
            raise ValueError("retries must be >= 0")
        self.mission_type = MissionType(mission_type)
        self.target_system = target_system
        self.target_component = target_component
        self.timeout_s = timeout_s
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self.fast_recovery = fast_recovery
        # With fast recovery: an upload's resend carries the items the vehicle may want
        # behind the one resent (a firmware that takes items sent ahead of its requests:
        # FirmwareProfile.transfer); False, the resent item alone.
        self.send_ahead = send_ahead
        self.state = State.IDLE
        self.result: MissionResult | None = None
        self.error: MissionTransferError | None = None
        self._events: deque[Event] = deque()
        self._deadline: float | None = None
        self._pending = None  # resent when the timer expires; None: just wait
        self._wait_s = timeout_s
        self._attempts = 0  # resends of the current message so far
        self._heard_at = -math.inf  # when the vehicle last sent anything
        self._phase = ""
        self._seq: int | None = None
        # Answer-after-message round trip, smoothed, and its deviation; ``rtt`` carries
        # them over from an earlier transfer on the same link, so that the first
        # losses of this one cost a round trip too, not item_timeout_s.
        self._srtt_s, self._rttvar_s = rtt if rtt is not None else (None, 0.0)
        self._rtt_from_opening = False  # the estimate is the opening exchange's alone
        self._backoff = 0  # fast-recovery resends of the current message so far
        self._what = f"{self.mission_type.name.lower()} {self._verb}"
        self._handlers = {}
        self._init()

    def _init(self) -> None:
        """Per-operation set-up, after the shared one."""

    # -- the caller's side -------------------------------------------------

    @property
    def deadline(self) -> float | None:
        """When poll() next has something to do, or None."""
        return self._deadline

    @property
    def rtt(self) -> tuple[float, float] | None:
        """(smoothed round trip, its deviation) in seconds, once measured (only fast
        recovery's waits use it)."""
        return None if self._srtt_s is None else (self._srtt_s, self._rttvar_s)

    @property
    def finished(self) -> bool:
        return self.state in (State.DONE, State.FAILED)

    def start(self, now: float) -> list:
        self._fire(self._start_trigger)
        self._heard_at = now
        return self._on_start(now)

    def heard(self, now: float) -> None:
        """The vehicle sent something (a heartbeat, telemetry): it is still there, and
        a loss is the link's. Harmless at any time."""
        self._heard_at = max(self._heard_at, now)

    def receive(self, msg, now: float) -> list:
        if self.state not in _ACTIVE:
            raise LocalProtocolError(f"{self._what}: receive() in state {self.state.name}")
        self.heard(now)
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return []
        if getattr(msg, "mission_type", self.mission_type) != self.mission_type:
            return []
        return handler(msg, now)

    def poll(self, now: float) -> list:
        """Resend or give up when the timer has expired. Harmless at any time."""
        if self._deadline is None or now < self._deadline or self.state not in _ACTIVE:
            return []
        wait_s, counts = self._retry_wait()
        if counts and self._attempts >= self.retries and self._vehicle_gone(now):
            return self._give_up(now)
        self._fire(Trigger.RETRY)
        self._attempts += counts
        self._deadline = now + wait_s
        log.debug("%s: resend %d/%d (%s)", self._what, self._attempts, self.retries, self._phase)
        return [] if self._pending is None else self._resend(now)

    def _vehicle_gone(self, now: float) -> bool:
        """Every retry used: give up if nothing at all came from the vehicle while they
        went out, or if it keeps sending but never answers (far more retries)."""
        silent = now - self._heard_at >= max(self.retries * self._wait_s, LOST_AFTER_S)
        return silent or self._attempts >= self.retries * HEARD_RETRY_FACTOR

    def cancel(self, now: float) -> list:
        """Stop; tells the vehicle (MISSION_ACK OPERATION_CANCELLED) when it has a say."""
        self._fire(Trigger.CANCEL)
        self._end_failed(MissionResult.CANCELLED, f"{self._what} cancelled{self._where()}")
        return self._cancel_messages()

    def next_event(self) -> Event | None:
        return self._events.popleft() if self._events else None

    # -- shared machinery ----------------------------------------------------

    def _fire(self, trigger: Trigger) -> None:
        table = TRANSITIONS[self.state]
        if trigger not in table:
            raise LocalProtocolError(f"{self._what}: {trigger.value} is not allowed in state {self.state.name}")
        new = table[trigger]
        if new is not None:
            self.state = new
        if self.state in (State.DONE, State.FAILED):
            self._deadline = None
            self._pending = None

    # Fast recovery (off unless asked for here, the spec's fixed timeouts otherwise; the
    # bridge asks for it where the firmware tolerates it, FirmwareProfile.transfer). While
    # items flow, the wait for the next answer adapts to the measured round trip
    # (the smoothed RTT plus four deviations, RFC 6298 style, doubled at
    # each resend, never above item_timeout_s, and only waits at that cap use up
    # a retry); the opening message (MISSION_COUNT, MISSION_REQUEST_LIST) is
    # resent after the same wait once the round trip is known (item_timeout_s
    # before), doubling up to timeout_s, so the patience is never less than the
    # spec's. Resending either early is harmless: a vehicle answers a repeated
    # COUNT before any item by asking for item 0 again, and a repeated
    # REQUEST_LIST with the same count. A loss costs a few round trips instead
    # of a full timeout.

    def _sample_rtt(self, rtt_s: float, opening: bool = False) -> None:
        if not (math.isfinite(rtt_s) and rtt_s > 0):
            return  # no clock ticked: not a measurement
        if self._srtt_s is None or (self._rtt_from_opening and not opening):
            # The opening exchange's round trip stands in until the first item's: the
            # vehicle's answer to it often waits behind a burst of telemetry (30 ms
            # against 12 at 57600 baud), which averaged in slowly.
            self._srtt_s, self._rttvar_s = rtt_s, rtt_s / 2
            self._rtt_from_opening = opening
        else:
            self._rttvar_s = 0.75 * self._rttvar_s + 0.25 * abs(self._srtt_s - rtt_s)
            self._srtt_s = 0.875 * self._srtt_s + 0.125 * rtt_s

    def _wait_range_s(self) -> tuple[float, float]:
        """Fast recovery's first wait and its cap in the current phase."""
        cap = self.timeout_s if self._phase in ("count", "list") else self.item_timeout_s
        if self._srtt_s is None or self._phase == "count":
            # MISSION_COUNT is never resent sooner than the spec's item timeout: ArduPilot
            # starts the upload again at every copy, and one the link holds back past the
            # upload's end leaves the vehicle in an upload nobody sends (DENIED to every
            # transfer until its own 8 s timeout: soak at 20 % loss with reordering).
            return self.item_timeout_s, cap
        rto = max(MIN_FAST_TIMEOUT_S, self._srtt_s + max(4 * self._rttvar_s, FAST_TIMEOUT_JITTER_S))
        return min(rto, self.item_timeout_s), cap

    def _item_wait_s(self) -> float:
        """How long to wait for the answer to what was just sent."""
        if not self.fast_recovery:
            return self.timeout_s if self._phase in ("count", "list") else self.item_timeout_s
        first, cap = self._wait_range_s()
        return min(cap, first * 2**self._backoff)

    def _retry_wait(self) -> tuple[float, bool]:
        """How long to wait after this resend, and whether it uses up a retry."""
        if not self.fast_recovery:
            return self._wait_s, True
        capped = self._item_wait_s() >= self._wait_range_s()[1]
        self._backoff += 1
        return self._item_wait_s(), capped

    def _resend(self, now: float) -> list:
        return [self._pending]

    def _arm(self, now: float, wait_s: float, pending, *, reset: bool = True) -> None:
        self._deadline = now + wait_s
        self._wait_s = wait_s
        self._pending = pending
        if reset:
            self._attempts = 0

    def _where(self) -> str:
        if self._seq is None:
            return f" ({self._phase})" if self._phase else ""
        return f" at item {self._seq}"

    def _end_failed(self, result: MissionResult, message: str) -> None:
        self.result = result
        self.error = MissionTransferError(
            message,
            result=result,
            mission_type=self.mission_type,
            phase=self._phase,
            stopped_at=self._seq,
        )
        self._events.append(Failed(self.error))
        log.info("%s", message)

    def _end_done(self, done: Done) -> None:
        self.result = MissionResult.ACCEPTED
        self._events.append(done)

    def _fail(self, result: MissionResult, message: str) -> list:
        self._fire(Trigger.FAIL)
        self._end_failed(result, message)
        return []

    def _give_up(self, now: float, reason: str = "") -> list:
        self._fire(Trigger.FAIL)
        reason = reason or f"no answer after {self.retries} retries"
        self._end_failed(MissionResult.TIMEOUT, f"{self._what} timed out{self._where()}: {reason}{self._timeout_note()}")
        return self._cancel_messages()

    def _timeout_note(self) -> str:
        return ""

    def _cancel_messages(self) -> list:
        """Sent when we cancel or give up: the vehicle may still be in the transfer."""
        if self._verb in ("upload", "download"):
            return [self._ack(MissionResult.OPERATION_CANCELLED)]
        return []

    def _ack(self, result: MissionResult):
        return mavlink.MAVLink_mission_ack_message(self.target_system, self.target_component, int(result), int(self.mission_type))

    def _rejected(self, msg) -> MissionResult:
        return MissionResult.from_wire(msg.type)


class MissionUploader(_Transfer):
    """Upload ``items`` as the vehicle asks for them (MISSION_REQUEST_INT or MISSION_REQUEST,
    both answered with MISSION_ITEM_INT)."""

    _start_trigger = Trigger.UPLOAD
    _verb = "upload"

    def __init__(
        self,
        items: Sequence[MissionItem],
        mission_type: MissionType = MissionType.MISSION,
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool = False,
        rtt: tuple[float, float] | None = None,
        send_ahead: bool = True,
    ) -> None:
        super().__init__(
            mission_type,
            target_system,
            target_component,
            timeout_s=timeout_s,
            item_timeout_s=item_timeout_s,
            retries=retries,
            fast_recovery=fast_recovery,
            rtt=rtt,
            send_ahead=send_ahead,
        )
        self.items = tuple(items)
        self.total = len(self.items)
        mt = int(self.mission_type)
        self._messages = [item_to_message(item, seq, target_system, target_component, mt) for seq, item in enumerate(self.items)]
        self._requested = bytearray(self.total)
        self._n_requested = 0
        self._sent = bytearray(self.total)  # items sent at least once (asked for, or ahead)
        self._n_sent = 0
        self._last_seq: int | None = None
        self._sent_at = [-math.inf] * self.total
        self._behind = bytearray(self.total)  # when last sent behind others: its place in that burst
        self._furthest_sent = -1
        self._dup_window_s = item_timeout_s / 4
        self._repeats = 0  # requests for the current item after the first
        self._opened_at = -math.inf  # when MISSION_COUNT went out
        self._nack: MissionResult | None = None
        self.sent_ahead = 0  # items sent before the vehicle asked for them (fast recovery)
        self._handlers = {
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
        }

    def _on_start(self, now: float) -> list:
        self._phase = "count"
        count = mavlink.MAVLink_mission_count_message(
            self.target_system, self.target_component, self.total, int(self.mission_type)
        )
        self._opened_at = now
        self._arm(now, self._item_wait_s(), count)
        return [count]

    def _on_request(self, msg, now: float) -> list:
        seq = msg.seq
        if seq >= self.total:
            log.debug("%s: request for seq %d of %d ignored", self._what, seq, self.total)
            return []
        recent = now - self._sent_at[seq] < self._dup_window(seq)
        if self._last_seq is not None and seq < self._last_seq:
            return self._on_older_request(seq, now, recent)
        if seq == self._last_seq:
            if recent:
                return []  # a link duplicate of the request we just answered
            self._repeats += 1
            if self._repeats > self.retries * REPEATS_PER_RETRY:
                return self._give_up(now, f"the vehicle asked for item {seq} {self._repeats} times without taking it")
        else:
            if self._attempts == 0 and self._backoff == 0 and (self._last_seq is None or not self._behind[self._last_seq]):
                # Karn: only an answer to a message sent once measures the round trip;
                # nor does one to an item that waited behind others on the wire.
                if self._last_seq is None:
                    self._sample_rtt(now - self._opened_at, opening=True)
                else:
                    self._sample_rtt(now - self._sent_at[self._last_seq])
            self._attempts = self._repeats = 0
            self._last_seq = seq
        self._backoff = 0
        self._note_requested(seq)
        self._seq = seq
        item = self._messages[seq]
        wait_s = self._item_wait_s()
        if recent and self._behind[seq]:
            # Sent a moment ago behind other items (fast recovery): its answer comes a
            # round trip after it reached the vehicle, which the items ahead delayed.
            # Waiting from now made every later wait expire early, and each early
            # resend delayed the next answer again.
            wait_s = max(wait_s, self._sent_at[seq] + (1 + self._behind[seq]) * wait_s - now)
        self._arm(now, wait_s, item, reset=False)
        if recent:
            return []  # sent a moment ago, ahead of this request (fast recovery)
        self._mark_sent(seq, now)
        return [item]

    def _on_older_request(self, seq: int, now: float, recent: bool) -> list:
        """A request for an item before the newest one asked for: a late copy that the
        link delayed or duplicated (a vehicle asks for item n+1 only once it has n), or
        a vehicle asking out of order. Answered, but where the upload stands (the item
        resent on a timeout, the next one sent ahead) stays at the newest request:
        going back there made a stalled upload resend only items the vehicle no longer
        wanted, and miss the final ACK of a vehicle that already held everything."""
        self._note_requested(seq)
        if recent:
            return []
        self._mark_sent(seq, now)
        return [self._messages[seq]]

    def _note_requested(self, seq: int) -> None:
        if not self._requested[seq]:
            self._requested[seq] = 1
            self._n_requested += 1
        all_asked = self._n_requested == self.total
        self._fire(Trigger.ALL_REQUESTED if all_asked and self.state is not State.AWAIT_ACK else Trigger.REQUEST)
        self._phase = "ack" if all_asked else "items"

    def _mark_sent(self, seq: int, now: float, behind: int = 0) -> None:
        """``behind``: how many items went out just ahead of it in the same burst."""
        self._sent_at[seq] = now
        self._behind[seq] = behind
        self._furthest_sent = max(self._furthest_sent, seq)
        if not self._sent[seq]:
            self._sent[seq] = 1
            self._n_sent += 1
            self._events.append(Progress(self._n_sent, self.total))

    # Fast recovery of an upload (see _Transfer): on expiry we resend the item and
    # send the next ones behind it (see _resend), so that a loss costs about one
    # round trip instead of the vehicle's own re-request timeout.

    def _dup_window(self, seq: int) -> float:
        """A request for ``seq`` within this of sending it was on its way before the
        item arrived: a link duplicate, a late copy, or (fast recovery) the vehicle
        asking for an item that we sent right behind the one it had just taken."""
        if self.fast_recovery and self._srtt_s is not None:
            # The vehicle asks for the item behind the one it took about a round trip
            # after we sent that one, and one item's time on the wire (less than a
            # round trip) later for each further item ahead in the burst. A request
            # for an item sent first is a duplicate only if it is much sooner: the
            # vehicle that lost it may ask again as soon as the next one arrives.
            return min(self._dup_window_s, (0.5 + self._behind[seq]) * self._srtt_s)
        return self._dup_window_s

    def _resend(self, now: float) -> list:
        if self._seq is None:
            return [self._pending]  # MISSION_COUNT
        out = [self._pending]
        self._mark_sent(self._seq, now)
        if not (self.fast_recovery and self.send_ahead):
            return out
        # Fast recovery sends, in order behind this item, every item the vehicle may
        # be waiting for: one past the furthest sent so far. If our item was lost
        # the vehicle takes them all; if its request was lost it ignores what it
        # holds (ArduPilot NACKs it, non-terminally) and takes the rest. Resending
        # only this item left a vehicle that had taken the one sent ahead, and
        # whose request for the next was lost, waiting for its own re-request.
        # Not capped: a vehicle that took a whole burst and lost its requests would
        # wait for its own re-requests, which at 30 % loss ran out first (soak).
        # The burst grows by one item an expiry, so the retries bound it.
        last = min(self.total - 1, self._furthest_sent + 1)
        for position, seq in enumerate(range(self._seq + 1, last + 1), start=1):
            out.append(self._messages[seq])
            self._mark_sent(seq, now, behind=position)
            self.sent_ahead += 1
        return out

    def _on_ack(self, msg, now: float) -> list:
        result = self._rejected(msg)
        if result is MissionResult.ACCEPTED:
            if self.state is State.AWAIT_REQUEST and self.total:
                # Nothing asked for yet: a late (repeated) ACK of an earlier upload.
                log.debug("%s: ACCEPTED before any request ignored", self._what)
                return []
            if self._n_sent < self.total:
                missing = self._sent.find(0)
                return self._fail(
                    MissionResult.PROTOCOL_ERROR,
                    f"{self._what}: the vehicle sent ACCEPTED after only {self._n_sent} "
                    f"of {self.total} items were sent (item {missing} never was); "
                    "the upload is not complete",
                )
            self._fire(Trigger.ACCEPTED)
            self._end_done(Done(opaque_id=opaque_id(msg)))
            return []
        if result is MissionResult.INVALID_SEQUENCE:
            # ArduPilot: a NACK for an out-of-order item, the upload goes on.
            self._nack = result
            log.debug("%s: INVALID_SEQUENCE after item %s, continuing", self._what, self._seq)
            return []
        if result is MissionResult.OPERATION_CANCELLED:
            text = "the vehicle cancelled it"
        else:
            text = f"the vehicle rejected it: {result.name} ({result.describe()})"
        return self._fail(result, f"{self._what} failed{self._where()}: {text}; it did not accept the new items")

    @property
    def all_requested(self) -> bool:
        """The vehicle asked for every item (whatever it then made of them)."""
        return self._n_requested == self.total

    @property
    def sent_all(self) -> bool:
        """Every item went out at least once: the vehicle may hold them all, whatever it said."""
        return self._n_sent == self.total

    def _timeout_note(self) -> str:
        note = f" (last NACK: {self._nack.name})" if self._nack else ""
        if not self.sent_all:
            return note + "; the vehicle did not accept the new items"
        # Items sent ahead (fast recovery) may have completed the upload unasked.
        return note + "; whether the vehicle accepted them is unknown"


class MissionDownloader(_Transfer):
    """Download the vehicle's items of one mission type; ``items`` holds them when done."""

    _start_trigger = Trigger.DOWNLOAD
    _verb = "download"

    #: A plan id the caller already holds the items of (a cache): when the vehicle's
    #: MISSION_COUNT carries it, the download ends there (Done.unchanged). 0: never.
    known_opaque_id = 0

    def _init(self) -> None:
        self.total: int | None = None
        self.opaque_id = 0
        self._items: list[MissionItem] = []
        self._asked_at = -math.inf
        self._error_seqs: set[int] = set()  # items an ERROR has answered once
        self._handlers = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_ACK": self._on_ack,
        }

    @property
    def items(self) -> tuple[MissionItem, ...]:
        return tuple(self._items)

    def _on_start(self, now: float) -> list:
        self._phase = "list"
        request = mavlink.MAVLink_mission_request_list_message(self.target_system, self.target_component, int(self.mission_type))
        self._asked_at = now
        self._arm(now, self._item_wait_s(), request)
        return [request]

    def _on_count(self, msg, now: float) -> list:
        if self.state is not State.AWAIT_COUNT:
            if msg.count != self.total:
                log.warning(
                    "%s: second MISSION_COUNT %d (was %s) ignored",
                    self._what,
                    msg.count,
                    self.total,
                )
            return []  # the answer to a resent MISSION_REQUEST_LIST
        self.total = msg.count
        self.opaque_id = opaque_id(msg)
        if self._attempts == 0 and self._backoff == 0:
            self._sample_rtt(now - self._asked_at, opening=True)
        if self.total == 0:
            return self._finish()
        if self.known_opaque_id and self.opaque_id == self.known_opaque_id:
            # The vehicle still holds the plan the caller knows: nothing to read. The ACK
            # ends the vehicle's side of the download (the spec's close of a transfer).
            self._fire(Trigger.LAST)
            self._seq = None
            self._end_done(Done(opaque_id=self.opaque_id, unchanged=True))
            return [self._ack(MissionResult.ACCEPTED)]
        self._fire(Trigger.COUNT)
        self._phase = "items"
        return self._request(0, now)

    def _request(self, seq: int, now: float) -> list:
        self._seq = seq
        self._backoff = 0
        self._asked_at = now
        request = mavlink.MAVLink_mission_request_int_message(
            self.target_system, self.target_component, seq, int(self.mission_type)
        )
        self._arm(now, self._item_wait_s(), request)
        return [request]

    def _on_item(self, msg, now: float) -> list:
        # Only the item asked for is taken: duplicates, late copies of an item
        # asked for twice, and out-of-order items are dropped, never stored twice.
        if self.state is not State.RECEIVING or msg.seq != len(self._items):
            return []
        if self._attempts == 0 and self._backoff == 0:
            self._sample_rtt(now - self._asked_at)  # Karn: never from an answer to a resend
        self._items.append(message_to_item(msg))
        done = len(self._items)
        self._events.append(Progress(done, self.total))
        if done == self.total:
            return self._finish()
        self._fire(Trigger.ITEM)
        return self._request(done, now)

    def _finish(self) -> list:
        self._fire(Trigger.LAST)
        self._seq = None
        self._end_done(Done(items=self.items, opaque_id=self.opaque_id))
        return [self._ack(MissionResult.ACCEPTED)]

    def _on_ack(self, msg, now: float) -> list:
        result = self._rejected(msg)
        if result in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE):
            return []  # not an answer to anything we sent; the timer goes on
        if result is MissionResult.ERROR and self.state is State.AWAIT_COUNT:
            # ArduPilot answers MISSION_REQUEST_LIST with a count or DENIED only; an ERROR
            # now is its answer to a duplicated item of the upload just finished (SITL soak).
            return []
        if result is MissionResult.ERROR and self.state is State.RECEIVING and self._seq not in self._error_seqs:
            # That stale ERROR can also arrive after the count, as on a lossy link in
            # the soak; ArduPilot's own ERROR for an item it cannot read (get_item) comes
            # again when asked again, so the item is asked for once more before failing.
            self._error_seqs.add(self._seq)
            log.debug("%s: ERROR while asking for item %s; asking again", self._what, self._seq)
            return self._request(self._seq, now)
        return self._fail(
            result,
            f"{self._what} failed{self._where()}: the vehicle answered {result.name} ({result.describe()})",
        )


class MissionClearer(_Transfer):
    """MISSION_CLEAR_ALL for one mission type, resent until a MISSION_ACK answers."""

    _start_trigger = Trigger.CLEAR
    _verb = "clear"

    def _init(self) -> None:
        self._handlers = {"MISSION_ACK": self._on_ack}

    def _on_start(self, now: float) -> list:
        self._phase = "clear"
        clear = mavlink.MAVLink_mission_clear_all_message(self.target_system, self.target_component, int(self.mission_type))
        self._arm(now, self.timeout_s, clear)
        return [clear]

    def _on_ack(self, msg, now: float) -> list:
        result = self._rejected(msg)
        if result is MissionResult.ACCEPTED:
            self._fire(Trigger.ACCEPTED)
            self._end_done(Done())
            return []
        return self._fail(result, f"{self._what} failed: the vehicle answered {result.name} ({result.describe()})")


class SetCurrent(_Transfer):
    """MISSION_SET_CURRENT, resent until MISSION_CURRENT reports ``seq``."""

    _start_trigger = Trigger.SET_CURRENT
    _verb = "set current"

    def __init__(
        self,
        seq: int,
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
    ) -> None:
        if seq < 0:
            raise ValueError("seq must be >= 0")
        super().__init__(
            MissionType.MISSION,
            target_system,
            target_component,
            timeout_s=timeout_s,
            item_timeout_s=timeout_s,
            retries=retries,
        )
        self._what = "set current item"  # of the mission, not of a fence or rally
        self.seq = seq
        self._handlers = {"MISSION_CURRENT": self._on_current}

    def _on_start(self, now: float) -> list:
        self._phase = "set_current"
        self._seq = self.seq
        msg = mavlink.MAVLink_mission_set_current_message(self.target_system, self.target_component, self.seq)
        self._arm(now, self.timeout_s, msg)
        return [msg]

    def _on_current(self, msg, now: float) -> list:
        if msg.seq != self.seq:
            return []  # a MISSION_CURRENT streamed before ours took effect
        self._fire(Trigger.ACCEPTED)
        self._end_done(Done())
        return []
