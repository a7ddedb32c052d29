"""The flight over MAVLink: the loop that runs the data path in real time, one code path for
``gcs-hybrid fly`` and ``gcs-hybrid sitl``.

Data path: **flight** runs mocap -> estimation -> control -> mavlink at the control rate, with the
reference, and writes the run through runlog. It holds the flight itself (:class:`Flight`:
pre-flight checks, arm, offboard, takeoff, trajectory, landing, disarm), its phases and
failsafes (its own, and the vehicle taken from it), the intake of mocap frames, the control
step, the operator's signals (Ctrl-C, SIGTERM), the status line and the summary, how a flight
ended (``flight_ending``: exit status and one line), the loop's delay histogram, the raised
scheduling priority, and ``sitl`` (``fly_sitl``: the SITL vehicle started as a child process
and flown).
"""
