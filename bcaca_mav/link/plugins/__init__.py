"""The parts of a vehicle link, one object each, as MAVSDK splits a System into
plugins: ``param`` (the parameter protocol), beside the mission transfers,
commands and telemetry that the Bridge drives. Each takes the Bridge's loop
(``run_machine``) and the target it talks to; none opens a socket itself."""
