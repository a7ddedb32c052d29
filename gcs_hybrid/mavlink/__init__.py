"""The MAVLink link to the vehicle, one module per concern (as MAVSDK's plug-ins).

Data path: mocap -> estimation -> control -> **mavlink** (the command goes out as a setpoint;
telemetry and acknowledgements come back). ``link`` is the connection (:class:`MavlinkLink`:
GCS HEARTBEAT, signing, sending), over a ``transport`` port per kind of endpoint (serial, UDP,
TCP on the asyncio loop, reads bounded per callback, the udpin peer lock to the vehicle heard
first), its ``inbox`` (the
``frames`` reader, subscriptions by message type) and its ``stats``, parsing its URL with
``endpoint``, writing what it carries to a tlog (:mod:`gcs_hybrid.runlog.tlog`);
``commands`` (COMMAND_LONG with ACK, retries), ``timesync`` (round trip and clock offset),
``vehicle_state`` (mode, armed, rates, landed state, restarts), ``echo`` (the vehicle's
ATTITUDE_TARGET against the setpoints sent), ``setpoints`` (SET_ATTITUDE_TARGET from a
command), ``autopilot`` (PX4 and ArduPilot modes), ``budget`` (bytes per second against a
radio). The SITL vehicle shares ``frames``, ``signing``, ``endpoint``, the PX4 modes of
``autopilot`` and the thrust map of ``setpoints``.
"""
