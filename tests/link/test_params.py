"""The parameter protocol's state machines, sans-IO, against a fake vehicle on a fake
clock: reads, the list, a set and its echo, losses, silence and bad values."""

from __future__ import annotations

import random
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError
from bcaca_mav.link.params import (
    ParamLister,
    ParamReader,
    ParamSetter,
    check_name,
    decode_value,
    encode_value,
    param_name,
)
from bcaca_mav.link.plugins.param import parse_assignment
from bcaca_mav.link.transfer import LocalProtocolError

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT32 = mavlink.MAV_PARAM_TYPE_INT32


class FakeVehicle:
    """Answers as ArduPilot does: PARAM_VALUE for a known name or index, nothing for an
    unknown one, the whole table for a list, the stored value as the echo of a set
    (a read-only name keeps its value). ``drop`` loses that share each way."""

    def __init__(self, table: dict[str, tuple[float, int]], *, drop: float = 0.0, seed: int = 0,
                 read_only: frozenset[str] = frozenset(), bytewise: bool = False, errors: bool = False) -> None:
        self.table = dict(table)
        self.names = list(table)
        self.drop = drop
        self.rng = random.Random(seed)
        self.read_only = read_only
        self.bytewise = bytewise
        self.errors = errors  # ArduPilot 4.8: PARAM_ERROR DOES_NOT_EXIST for an unknown name
        self.received: list = []

    def _value(self, name: str, index: int):
        value, kind = self.table[name]
        raw = encode_value(value, kind, self.bytewise)
        return mavlink.MAVLink_param_value_message(name.encode(), raw, kind, len(self.names), index)

    def handle(self, msg) -> list:
        if self.rng.random() < self.drop:
            return []
        self.received.append(msg)
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index >= len(self.names):
                    return []
                return [self._value(self.names[msg.param_index], msg.param_index)]
            name = param_name(msg)
            if name in self.table:
                return [self._value(name, 65535)]
            if self.errors:
                return [mavlink.MAVLink_param_error_message(255, 190, name.encode(), -1,
                                                            mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)]
            return []
        if kind == "PARAM_REQUEST_LIST":
            return [self._value(n, i) for i, n in enumerate(self.names)]
        if kind == "PARAM_SET":
            name = param_name(msg)
            if name not in self.table:
                return []
            if name not in self.read_only:
                kind_ = self.table[name][1]
                self.table[name] = (decode_value(msg.param_value, kind_, self.bytewise), kind_)
            return [self._value(name, self.names.index(name))]
        return []


def run(machine, vehicle: FakeVehicle, *, limit_s: float = 120.0) -> float:
    """Drive ``machine`` against ``vehicle`` on a fake clock; the simulated seconds it took."""
    now = 0.0
    outbox = list(machine.start(now))
    while not machine.finished:
        for msg in outbox:
            for reply in vehicle.handle(msg):
                if vehicle.rng.random() >= vehicle.drop:
                    outbox_next = machine.receive(reply, now + 0.001)
                    outbox.extend(outbox_next)
        outbox = []
        if machine.finished:
            break
        deadline = machine.deadline
        now = max(now + 0.001, deadline if deadline is not None else now + 0.1)
        machine.heard(now)  # the vehicle's heartbeats go on
        outbox = list(machine.poll(now))
        assert now < limit_s, "the machine never finished"
    return now


TABLE = {"AIRSPEED_CRUISE": (22.0, REAL32), "ROLL_LIMIT_DEG": (65.0, REAL32), "RTL_AUTOLAND": (0.0, INT8),
         "WP_RADIUS": (50.0, mavlink.MAV_PARAM_TYPE_INT16)}


def test_a_read_gets_every_name_and_reports_the_unknown_one_missing():
    reader = ParamReader(["ROLL_LIMIT_DEG", "RTL_AUTOLAND", "NO_SUCH"])
    took_s = run(reader, FakeVehicle(TABLE))
    assert reader.error is None
    assert reader.values["ROLL_LIMIT_DEG"].value == 65.0 and reader.values["RTL_AUTOLAND"].is_integer
    assert reader.missing == ("NO_SUCH",)
    # Once answers showed the round trip, a silent name costs a fraction of the full timeouts.
    assert took_s < reader.timeout_s * 2


def test_a_name_the_vehicle_says_it_lacks_is_missing_at_once():
    vehicle = FakeVehicle(TABLE, errors=True)
    reader = ParamReader(["ROLL_LIMIT_DEG", "WPNAV_SPEED"])
    took_s = run(reader, vehicle)
    assert reader.missing == ("WPNAV_SPEED",) and "ROLL_LIMIT_DEG" in reader.values
    assert sum(m.get_type() == "PARAM_REQUEST_READ" for m in vehicle.received) == 2  # asked once each
    assert took_s < 0.1


@pytest.mark.parametrize("seed", range(10))
def test_a_read_survives_a_lossy_link(seed):
    reader = ParamReader(list(TABLE))
    run(reader, FakeVehicle(TABLE, drop=0.2, seed=seed))
    assert reader.error is None and set(reader.values) == set(TABLE) and not reader.missing


def test_a_read_from_a_vehicle_gone_silent_fails():
    reader = ParamReader(["ROLL_LIMIT_DEG"])
    now = 0.0
    reader.start(now)
    while not reader.finished:
        now = reader.deadline if reader.deadline is not None else now + 0.5
        reader.poll(now)  # no heard(): nothing at all from the vehicle
    assert reader.error is not None and "went silent" in str(reader.error)


@pytest.mark.parametrize("drop", [0.0, 0.2])
def test_the_list_gets_every_index_even_when_the_stream_loses_some(drop):
    table = {f"P{i:03d}": (float(i), REAL32) for i in range(120)}
    lister = ParamLister()
    run(lister, FakeVehicle(table, drop=drop, seed=3))
    assert lister.error is None, lister.error
    assert lister.count == 120 and not lister.missing
    assert {n: v.value for n, v in lister.values.items()} == {n: v for n, (v, _) in table.items()}


def test_a_set_is_done_on_its_echo():
    vehicle = FakeVehicle(TABLE)
    setter = ParamSetter("RTL_AUTOLAND", 2, INT8)
    run(setter, vehicle)
    assert setter.error is None and setter.value.value == 2 and vehicle.table["RTL_AUTOLAND"][0] == 2


def test_a_value_the_vehicle_keeps_its_own_fails_naming_both():
    setter = ParamSetter("RTL_AUTOLAND", 2, INT8, retries=2)
    run(setter, FakeVehicle(TABLE, read_only=frozenset({"RTL_AUTOLAND"})))
    assert setter.error is not None
    assert "kept RTL_AUTOLAND at 0 (asked for 2" in str(setter.error)


def test_a_float_set_compares_at_float32():
    vehicle = FakeVehicle(TABLE)
    setter = ParamSetter("AIRSPEED_CRUISE", 22.1, REAL32)
    run(setter, vehicle)
    assert setter.error is None


def test_px4_packs_integers_bytewise():
    vehicle = FakeVehicle({"MIS_TKO_LAND_REQ": (3.0, INT32)}, bytewise=True)
    reader = ParamReader(["MIS_TKO_LAND_REQ"], bytewise=True)
    run(reader, vehicle)
    assert reader.values["MIS_TKO_LAND_REQ"].value == 3.0
    # Read as ArduPilot's cast, the same bytes are a denormal float, not 3.
    assert decode_value(encode_value(3, INT32, True), INT32, False) != 3.0


@given(st.integers(min_value=-(2**31), max_value=2**31 - 1))
def test_bytewise_int32_round_trips(value):
    assert decode_value(encode_value(value, INT32, True), INT32, True) == value


@given(st.floats(allow_nan=False, allow_infinity=False, width=32))
def test_a_float_is_sent_as_itself(value):
    assert decode_value(encode_value(value, REAL32, True), REAL32, True) == value
    assert struct.pack("<f", encode_value(value, REAL32, False)) == struct.pack("<f", value)


def test_calls_out_of_order_are_local_errors():
    reader = ParamReader(["A"])
    with pytest.raises(LocalProtocolError):
        reader.poll(0.0)
    reader.start(0.0)
    with pytest.raises(LocalProtocolError):
        reader.start(0.0)


@pytest.mark.parametrize("name", ["", "A" * 17, "HAS SPACE", "ÜMLAUT"])
def test_bad_names_are_refused(name):
    with pytest.raises(ValueError):
        check_name(name)


@pytest.mark.parametrize("text", ["RTL_AUTOLAND", "RTL_AUTOLAND=", "=2", "RTL_AUTOLAND=two", "X=nan",
                                  "A_VERY_LONG_PARAMETER_NAME=1"])
def test_bad_assignments_are_one_line_naming_the_form(text):
    with pytest.raises(ConfigError) as info:
        parse_assignment(text)
    assert "NAME=VALUE" in str(info.value) and "\n" not in str(info.value)


def test_an_assignment_is_a_name_and_a_number():
    assert parse_assignment("RTL_AUTOLAND=2") == ("RTL_AUTOLAND", 2.0)
