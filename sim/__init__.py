"""bcaca-sim: a simulated MAVLink vehicle for ground-station tests.

An independent second implementation of the vehicle side of MAVLink (it shares
nothing with bcaca_mav but pymavlink): heartbeat and telemetry, the mission
protocol for mission, fence and rally plans, commands, a kinematic copter or
plane flying the mission faster than real time, MAVLink 2 signing, and a lossy
link for fault tests.

    from sim import Simulator, SimulatorConfig
    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", speedup=50)) as sim:
        url = sim.connect_url          # e.g. "udpout:127.0.0.1:53211" for pymavlink
        v = sim.vehicle(1)             # v.mission(), v.armed, v.mode, v.track, v.params, ...

The vehicle answers the MAVLink parameter protocol with its firmware's names,
types and defaults (sim/firmware), and flies with them; tests change them with
``SimulatorConfig(params={"WP_SPD": 5.0})`` (``--param WP_SPD=5``) or PARAM_SET.

Units: degrees, metres, seconds; names say which (alt_m, speed_m_s, timeout_s).
"""

from .config import SimulatorConfig
from .items import FenceBreach, Firmware, MissionItem, MissionType, TrackPoint, VehicleType
from .server import Simulator, SimulatorCore, VehicleHandle
from .signing import SigningKeyError, SigningStats, load_key

__all__ = [
    "FenceBreach",
    "Firmware",
    "MissionItem",
    "MissionType",
    "Simulator",
    "SimulatorConfig",
    "SimulatorCore",
    "SigningKeyError",
    "SigningStats",
    "TrackPoint",
    "VehicleHandle",
    "VehicleType",
    "load_key",
]
