"""Parameters of the vehicle on the link: read some, list all, set one and read it back."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from bcaca_mav.errors import ConfigError
from bcaca_mav.link.params import ParamError, ParamLister, ParamReader, ParamSetter, ParamValue, check_name

log = logging.getLogger(__name__)


class _Loop(Protocol):
    target_system: int
    target_component: int
    param_bytewise: bool

    def run_machine(self, machine) -> None: ...


@dataclass(frozen=True)
class ParamRead:
    """What a read found: the values by name, and the names the vehicle never answered for."""

    values: dict[str, ParamValue]
    missing: tuple[str, ...]


@dataclass(frozen=True)
class ParamChange:
    """A parameter set and read back: its value before and the vehicle's echo."""

    name: str
    before: ParamValue
    after: ParamValue

    def line(self) -> str:
        if self.before.value == self.after.value:
            return f"{self.name} is {self.after.shown()} already"
        return f"{self.name} set from {self.before.shown()} to {self.after.shown()} (read back)"


class Param:
    """The parameter protocol over one Bridge's link (bcaca_mav.link.params)."""

    def __init__(self, loop: _Loop, *, timeout_s: float, retries: int) -> None:
        self._loop = loop
        self.timeout_s = timeout_s
        self.retries = retries

    def _options(self) -> dict:
        return {"timeout_s": self.timeout_s, "retries": self.retries, "bytewise": self._loop.param_bytewise}

    def get(self, names: Iterable[str]) -> ParamRead:
        """Read the named parameters; a name the vehicle never answers for is missing."""
        reader = ParamReader(names, self._loop.target_system, self._loop.target_component, **self._options())
        self._loop.run_machine(reader)
        if reader.error is not None:
            raise reader.error
        log.info("read %d parameters (%d missing)", len(reader.values), len(reader.missing))
        return ParamRead(values=dict(reader.values), missing=reader.missing)

    def get_all(self) -> dict[str, ParamValue]:
        """Every parameter the vehicle has (PARAM_REQUEST_LIST, the lost ones by index)."""
        lister = ParamLister(self._loop.target_system, self._loop.target_component, **self._options())
        self._loop.run_machine(lister)
        if lister.error is not None:
            raise lister.error
        return dict(sorted(lister.values.items()))

    def set(self, name: str, value: float) -> ParamChange:
        """Set one parameter and read it back; the vehicle's type for it is read first.
        A name the vehicle does not have is a ConfigError; a value it keeps otherwise, a ParamError."""
        check_name(name)
        if not math.isfinite(value):
            raise ConfigError(f"--set-param {name}: the value must be a finite number, got {value}")
        read = self.get([name])
        if name not in read.values:
            raise ConfigError(f"--set-param {name}: the vehicle has no parameter {name} "
                              f"(it did not answer {self.retries + 1} requests for it)")
        before = read.values[name]
        if before.is_integer and value != int(value):
            raise ConfigError(f"--set-param {name}={value:g}: {name} is an integer parameter on this vehicle")
        setter = ParamSetter(name, value, before.param_type, self._loop.target_system,
                             self._loop.target_component, **self._options())
        self._loop.run_machine(setter)
        if setter.error is not None:
            raise setter.error
        assert setter.value is not None
        change = ParamChange(name, before, setter.value)
        log.info("%s", change.line())
        return change


def parse_assignment(text: str, flag: str = "--set-param") -> tuple[str, float]:
    """NAME=VALUE as a user types it, or a ConfigError saying what is valid."""
    name, sep, value = text.partition("=")
    name = name.strip()
    try:
        if not sep:
            raise ValueError
        check_name(name)
        number = float(value)
        if not math.isfinite(number):
            raise ValueError
    except ValueError:
        raise ConfigError(f"{flag} {text!r}: give NAME=VALUE, a parameter name of at most 16 characters "
                          "and a finite number (RTL_AUTOLAND=2)") from None
    return name, number


__all__ = ["Param", "ParamChange", "ParamError", "ParamRead", "parse_assignment"]
