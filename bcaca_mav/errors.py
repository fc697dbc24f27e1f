"""The error hierarchy: one base, one child per kind of failure.

The CLI maps them to exit codes: ConfigError and friends -> 2 (bad input),
NoPathError and UnflyableError -> 3, link and vehicle errors -> 4.
"""

from __future__ import annotations

import reprlib

_SHORT = reprlib.Repr()
_SHORT.maxstring = _SHORT.maxother = 60
_SHORT.maxlong = 40
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = 4
_SHORT.maxlevel = 2


def shown(value: object) -> str:
    """repr() for an error message: a value a file or a user typed, cut short, so that
    a 100 kB string or a nested list of a million cells still makes one readable line."""
    return _SHORT.repr(value)


class BcacaMavError(Exception):
    """Base of every error the library raises on purpose."""

    exit_code = 1


class ConfigError(BcacaMavError, ValueError):
    """A mission file, map file or argument is malformed. The message names the
    file and key path and says what would be valid."""

    exit_code = 2


class FormatError(ConfigError):
    """A mission file (.plan, .waypoints) cannot be read: names file and line or field."""


class NoPathError(BcacaMavError):
    """No path exists from start to goal under the move rules."""

    exit_code = 3


class UnflyableError(BcacaMavError):
    """The vehicle cannot fly the mission: a leg too short for a turn, a takeoff or
    landing that does not fit, or a predicted track closer to an obstacle than the
    clearance margin. The message names the waypoint and what is missing."""

    exit_code = 3


class TurnLimitError(BcacaMavError):
    """A path would make the vehicle turn more sharply than its limit at a waypoint."""

    exit_code = 2


class LinkError(BcacaMavError):
    """The MAVLink link or the vehicle failed: no heartbeat, refused command, ..."""

    exit_code = 4


class MissionTransferError(LinkError):
    """A mission, fence or rally transfer ended without success.

    ``result`` is a :class:`bcaca_mav.link.results.MissionResult` (every
    MAV_MISSION_RESULT, plus TIMEOUT, CANCELLED and PROTOCOL_ERROR);
    ``mission_type`` the MissionType moved; ``phase`` where the exchange stopped
    ("count", "items", "ack", "list", "clear", "set_current", "verify") and
    ``stopped_at`` the item seq it stopped at, or None.
    """

    def __init__(self, message, *, result, mission_type=None, phase="", stopped_at=None):
        super().__init__(message)
        self.result = result
        self.mission_type = mission_type
        self.phase = phase
        self.stopped_at = stopped_at
