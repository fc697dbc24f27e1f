"""The parts of a vehicle link, one object each, as MAVSDK splits a System into
plugins, each an attribute of the Bridge:

- ``mission_raw`` (MissionRaw): mission, fence and rally upload (read back and
  recovered on failure), download, clear, set the current item;
- ``action`` (Action): commands, arm, disarm, modes, the mission started, the
  wait for a vehicle just booted;
- ``telemetry_plugin`` (Telemetry): the flight monitor's telemetry, the flight
  followed, where the vehicle and its home are, its pre-arm reasons, the last
  message of each type;
- ``param`` (Param): the parameter protocol.

Each takes the Bridge's loop (``run_machine`` and the steps under it) and the
target it talks to; none opens a socket itself, and none imports the Bridge."""
