"""How to reach a vehicle: the link options as one value, built once (the CLI
from its flags) and handed to every job that opens a link."""

from __future__ import annotations

import os
from dataclasses import dataclass

from bcaca_mav.link.plan_cache import PlanCache


@dataclass(frozen=True)
class LinkOptions:
    """``connect_url``: udpin:/udpout:/tcp:/tcpin: or a serial device (None: a job
    that can starts the bundled simulator). ``target_system`` / ``target_component``
    pick one vehicle on a link that carries several; ``signing_key`` a key file (or
    32 raw bytes) for MAVLink 2 signing; ``fast_recovery`` lets transfers adapt to
    the measured round trip (None: as the firmware tolerates, False: the spec's
    timing); ``allow_remote`` permits listening beyond loopback; ``plan_cache_dir``
    keeps the plans known on the vehicle between processes (None: for the session)."""

    connect_url: str | None = None
    baud: int = 57600
    heartbeat_timeout_s: float = 10.0
    signing_key: str | os.PathLike | bytes | None = None
    fast_recovery: bool | None = None
    allow_remote: bool = False
    target_system: int | None = None
    target_component: int | None = None
    plan_cache_dir: str | os.PathLike | None = None

    def connect_kwargs(self) -> dict:
        """Bridge.connect's keywords for these options (the URL aside)."""
        return {"timeout_s": self.heartbeat_timeout_s, "signing_key": self.signing_key, "baud": self.baud,
                "fast_recovery": self.fast_recovery, "allow_remote": self.allow_remote,
                "target_system": self.target_system, "target_component": self.target_component,
                "plan_cache": self.plan_cache()}

    def plan_cache(self) -> PlanCache | None:
        """The plans known on the vehicle kept in ``plan_cache_dir`` (None: the session's own)."""
        return None if self.plan_cache_dir is None else PlanCache(self.plan_cache_dir)
