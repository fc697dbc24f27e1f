"""What the bridge knows a vehicle holds: plans read or uploaded before, by opaque id.

An upload reads the vehicle's previous plan first, so that a failure can put it back.
Over a lossy link that read costs as much as the upload; it is needed only when the
bridge does not already know the plan. MAVLink 2's opaque plan id (MISSION_COUNT,
MISSION_ACK) says which plan the vehicle holds: the id changes whenever the plan does
(another ground station's upload too). So the plan is kept here, per vehicle and
mission type, with the id it was read or uploaded under, and trusted only while the
vehicle's MISSION_COUNT carries that same id (MissionDownloader's ``known_opaque_id``).
An id of 0 means "the firmware does not fill it" (ArduPilot 4.8): nothing is kept and
the plan is read as before.

In memory the cache lives as long as a Bridge's session. On disk (the CLI, one
process per command) it is one JSON file per vehicle and mission type under
``$XDG_CACHE_HOME/bcaca-mav`` (else ``~/.cache/bcaca-mav``); a file that cannot be
read, does not parse, or names another vehicle, type or id is ignored, never trusted.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import re
import tempfile
from pathlib import Path

from bcaca_mav.mission.items import MissionItem, MissionType

log = logging.getLogger(__name__)

FORMAT = 1
_ITEM_FIELDS = tuple(f.name for f in dataclasses.fields(MissionItem))


def default_directory() -> Path:
    """Where the CLI keeps plans between runs."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bcaca-mav"


class PlanCache:
    """Plans by (vehicle, mission type): ``get`` gives (opaque id, items) or None."""

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = None if directory is None else Path(directory)
        self._known: dict[tuple[str, MissionType], tuple[int, tuple[MissionItem, ...]]] = {}

    def get(self, vehicle: str, mission_type: MissionType) -> tuple[int, tuple[MissionItem, ...]] | None:
        mission_type = MissionType(mission_type)
        entry = self._known.get((vehicle, mission_type))
        if entry is None and self.directory is not None:
            entry = self._load(vehicle, mission_type)
            if entry is not None:
                self._known[(vehicle, mission_type)] = entry
        return entry

    def put(self, vehicle: str, mission_type: MissionType, opaque_id: int, items) -> None:
        """Keep ``items`` as what the vehicle holds under ``opaque_id`` (0: forget instead)."""
        mission_type = MissionType(mission_type)
        if not opaque_id:
            self.forget(vehicle, mission_type)
            return
        entry = (int(opaque_id), tuple(items))
        self._known[(vehicle, mission_type)] = entry
        if self.directory is not None:
            self._save(vehicle, mission_type, entry)

    def forget(self, vehicle: str, mission_type: MissionType) -> None:
        mission_type = MissionType(mission_type)
        self._known.pop((vehicle, mission_type), None)
        if self.directory is not None:
            try:
                self._path(vehicle, mission_type).unlink()
            except OSError:
                pass

    # -- on disk ------------------------------------------------------------------

    def _path(self, vehicle: str, mission_type: MissionType) -> Path:
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", vehicle)
        return self.directory / f"{safe}.{mission_type.name.lower()}.json"

    def _load(self, vehicle: str, mission_type: MissionType) -> tuple[int, tuple[MissionItem, ...]] | None:
        path = self._path(vehicle, mission_type)
        try:
            data = json.loads(path.read_text())
            if (data.get("format"), data.get("vehicle"), data.get("mission_type")) != (FORMAT, vehicle, int(mission_type)):
                raise ValueError("another vehicle, type or format")
            opaque_id = data["opaque_id"]
            if not isinstance(opaque_id, int) or isinstance(opaque_id, bool) or not 0 < opaque_id < 2**32:
                raise ValueError("no opaque id")
            items = tuple(_item(row) for row in data["items"])
        except FileNotFoundError:
            return None
        except (OSError, ValueError, TypeError, KeyError, AttributeError) as err:
            log.info("plan cache %s ignored: %s", path, err)
            return None
        return opaque_id, items

    def _save(self, vehicle: str, mission_type: MissionType, entry: tuple[int, tuple[MissionItem, ...]]) -> None:
        data = {
            "format": FORMAT,
            "vehicle": vehicle,
            "mission_type": int(mission_type),
            "opaque_id": entry[0],
            "items": [dataclasses.asdict(item) for item in entry[1]],
        }
        path = self._path(vehicle, mission_type)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as out:
                json.dump(data, out)
            os.replace(out.name, path)
        except OSError as err:
            log.info("plan cache %s not written: %s", path, err)


def _item(row) -> MissionItem:
    if not isinstance(row, dict) or set(row) - set(_ITEM_FIELDS):
        raise ValueError(f"not an item: {row!r}")
    item = MissionItem(**row)
    for name in ("command", "frame", "x", "y"):
        if not isinstance(getattr(item, name), int):
            raise ValueError(f"item {name} is not an integer")
    for name in ("param1", "param2", "param3", "param4", "z"):
        if not isinstance(getattr(item, name), (int, float)):
            raise ValueError(f"item {name} is not a number")
    return item
