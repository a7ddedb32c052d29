"""Motion-capture input: the sources of poses, their frame conventions and the sanity gate.

Data path: **mocap** -> estimation -> control. A source yields :class:`PoseFrame` values in
NED / FRD on the ground station's clock (``async for frame in source``) and counts what it
received, accepted and rejected (:class:`MocapStats`; both in ``pipeline``, with the path each
pose takes): ``mavlink_source`` (ATT_POS_MOCAP / ODOMETRY over UDP, :class:`MavlinkMocapSource`,
its datagrams decoded by ``mavlink_poses``), ``motioncapture_source`` with its child process
``motioncapture_worker`` (libmotioncapture). ``frames`` converts each convention to NED / FRD
once at the input, ``gate`` rejects poses that cannot be true, ``verdicts`` sorts the rejected
ones (disagreeing, stale, broken), ``frozen`` tells a tracker that froze (its pose repeated, or
still while the commands move it), ``forward`` encodes the pose for the vehicle's own estimator
(ODOMETRY, VISION_POSITION_ESTIMATE).
"""
