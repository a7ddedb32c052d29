"""MotionCaptureSource on libmotioncapture's mock backend (and its timeouts)."""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest

from gcs_hybrid.clock import wall_clock
from gcs_hybrid.config import MocapInputConfig
from gcs_hybrid.errors import MocapSourceError
from gcs_hybrid.mocap.motioncapture_source import MotionCaptureSource
from gcs_hybrid.rotations import quat_from_axis_angle, quat_to_matrix, rot_z

pytest.importorskip("motioncapture")

#: A mock body 3 m up, 2 m to the west (Z-up), turned 90 deg to the left about z up.
Q_LEFT = quat_from_axis_angle(np.array([0.0, 0.0, math.pi / 2]))
MOCK_BODY = "mqx(1,2,3,{},{},{},{})".format(*Q_LEFT)


def cfg(**kw) -> MocapInputConfig:
    c = MocapInputConfig(**{"source": "motioncapture", "backend": "mock", "time_base": "receive",
                            "frame": "zup", "latency_s": 0.004, **kw})
    c.validate("mocap_input")
    return c


def mock(rigid_bodies: str = MOCK_BODY, hz: int = 200) -> dict[str, str]:
    return {"rigid_bodies": rigid_bodies, "frequency": str(hz)}


def test_mock_frames_converted_from_zup() -> None:
    async def main() -> None:
        async with MotionCaptureSource(cfg(), options=mock()) as source:
            async with asyncio.timeout(5.0):
                frames = [await anext(source) for _ in range(5)]
            s = source.stats
        for f in frames:
            np.testing.assert_allclose(f.position, [1.0, -2.0, -3.0], atol=1e-6)
            np.testing.assert_allclose(f.rotation, rot_z(-math.pi / 2), atol=1e-6)
            np.testing.assert_allclose(quat_to_matrix(f.quaternion), f.rotation, atol=1e-12)
            assert f.t_capture == pytest.approx(f.t_receive - 0.004)
        assert all(b.t_receive > a.t_receive for a, b in zip(frames, frames[1:], strict=False))
        assert (s.received, s.accepted, s.rejected) == (5, 5, {})
        assert s.rate_hz > 0

    asyncio.run(main())


def test_missing_rigid_body_and_frame_timeouts_are_counted() -> None:
    async def main() -> None:
        c = cfg(rigid_body="other", timeout_s=0.1)
        async with MotionCaptureSource(c, options=mock(hz=20)) as source:
            with pytest.raises(TimeoutError):
                async with asyncio.timeout(0.3):
                    await anext(source)
            assert source.stats.rejected["rigid_body_missing"] >= 3
        async with MotionCaptureSource(c, options=mock(hz=1)) as source:
            with pytest.raises(TimeoutError):
                async with asyncio.timeout(0.35):
                    await anext(source)
            assert source.stats.timeouts >= 2

    asyncio.run(main())


def test_close_ends_iteration() -> None:
    async def main() -> None:
        source = MotionCaptureSource(cfg(), options=mock(hz=1))
        await source.start()
        task = asyncio.create_task(anext(source))
        await asyncio.sleep(0.05)
        await source.aclose()
        with pytest.raises(StopAsyncIteration):
            async with asyncio.timeout(1.0):
                await task

    asyncio.run(main())


def test_connect_errors_are_one_line() -> None:
    async def main() -> None:
        with pytest.raises(MocapSourceError, match="cannot connect to nosuch at 127.0.0.1: "
                                                   "RuntimeError: Unknown motion capture type"):
            await MotionCaptureSource(cfg(backend="nosuch")).start()
        # libmotioncapture 1.1's vicon connect blocks (holding the GIL) with no server
        source = MotionCaptureSource(cfg(backend="vicon", connect_timeout_s=0.5))
        with pytest.raises(MocapSourceError, match="no connection to vicon at 127.0.0.1 "
                                                   "within 0.5 s"):
            await source.start()

    asyncio.run(main())


def test_config_requires_receive_time_base() -> None:
    with pytest.raises(ValueError, match="time_base: expected 'receive' with source"):
        cfg(time_base="vehicle")


def test_frames_read_late_are_received_when_the_client_had_them() -> None:
    """The loop busy for 0.3 s while the client streams at 100 Hz: the frames that waited in the
    pipe are received when the client had them (its stamps), 10 ms apart, not all at once when
    the loop read them."""
    clock = wall_clock()

    async def main() -> None:
        async with MotionCaptureSource(cfg(), clock, options=mock(hz=100)) as source:
            async with asyncio.timeout(5.0):
                await anext(source)
                time.sleep(0.3)  # the loop does not run: a stall of the ground station
                read_from = clock()
                frames = [await anext(source) for _ in range(10)]
        received = np.array([f.t_receive for f in frames])
        assert received[0] < read_from - 0.2 and np.all(np.diff(received) > 0.005)

    asyncio.run(main())
