"""The libmotioncapture client process behind motioncapture_source.MotionCaptureSource.

Run as ``python -m gcs_hybrid.mocap.motioncapture_worker SPEC`` with SPEC a JSON object
``{"backend": str, "options": {str: str}, "rigid_body": str}``. It connects, then after every
``waitForNextFrame()`` writes one JSON line to its stdout: ``{"connected": true}`` once, then
``{"p": [x, y, z], "q": [w, x, y, z], "t": T}`` (the system's own frame and units; ``T`` the
host's real time [s since the epoch] the frame came at, so that a ground station that reads the
line late still knows when it arrived) or ``{"missing": true}`` when the rigid body is not in the
frame; on any error ``{"error": "..."}`` and exit status 1. The library's own prints go to
stderr.

It is a separate process because libmotioncapture's ``connect`` can block for good while holding
the GIL (seen with the vicon backend of motioncapture 1.1 and an unreachable host), which no
thread-side timeout can interrupt; a process can be killed.
"""

from __future__ import annotations

import json
import os
import sys
from typing import TextIO

from gcs_hybrid.clock import wall


def run(spec: dict, out: TextIO) -> None:
    """Connect and stream frames to ``out`` until the reader goes away."""
    import motioncapture

    mocap = motioncapture.connect(spec["backend"], dict(spec["options"]))
    out.write('{"connected": true}\n')
    out.flush()
    name = spec["rigid_body"]
    while True:
        mocap.waitForNextFrame()
        arrived = wall.unix_now()
        body = mocap.rigidBodies.get(name)
        if body is None:
            out.write('{"missing": true}\n')
        else:
            r = body.rotation
            line = {"p": [float(v) for v in body.position],
                    "q": [float(r.w), float(r.x), float(r.y), float(r.z)], "t": arrived}
            out.write(json.dumps(line) + "\n")
        out.flush()


def main() -> int:
    protocol = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the SDKs print to stdout; keep the protocol stream clean
    try:
        run(json.loads(sys.argv[1]), protocol)
    except BrokenPipeError:
        return 0
    except Exception as exc:  # every failure is reported to the source, one line
        protocol.write(json.dumps({"error": f"{type(exc).__name__}: {exc}"}) + "\n")
        protocol.flush()
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
