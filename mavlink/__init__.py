"""The project's one MAVLink layer, used by the bridge, the agent and the log tools.

- ``mavlink.dialect``: the MAVLink 2 ardupilotmega dialect and codec objects;
- ``mavlink.connection``: pymavlink's ``mavutil`` (connections), set to MAVLink 2 before import;
- ``mavlink.modes``: ArduPlane's flight-mode numbers and names;
- ``mavlink.attitude``: quaternions and Euler angles as the messages carry them;
- ``mavlink.signing``: MAVLink 2 signing set-up and refusal reasons; ``mavlink.signing_key``: keys as users write them;
- ``mavlink.tlog``: .tlog writing and reading;
- ``mavlink.dataflash``: ArduPilot DataFlash (.bin) logs, read with pymavlink's DFReader.

Imports no other package of the project: what is said over MAVLink is defined here.
"""
