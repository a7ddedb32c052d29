"""The pre-flight GO / NO-GO checks, before anything is armed (and all of ``--dry-run``): the
window observed (:class:`gcs_hybrid.preflight.observe.Observer`), every check judged
(:func:`gcs_hybrid.preflight.evaluate.evaluate`), the table printed, each row logged as a
``preflight`` event."""

from __future__ import annotations

from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.mocap.mavlink_source import PoseFrame
from gcs_hybrid.preflight.evaluate import evaluate
from gcs_hybrid.preflight.observe import Observer
from gcs_hybrid.preflight.verdict import CheckResult, table


async def preflight_checks(ctx: Context, conn: Connections, frames: list[PoseFrame],
                           window_s: float) -> list[CheckResult]:
    """Observe for ``window_s`` [s], judge, print and log; the rows (``frames``: the list the
    mocap pump fills)."""
    obs = await Observer(ctx, conn, frames, window_s).observe()
    results = evaluate(obs, ctx.cfg)
    ctx.say(table(results))
    for r in results:
        ctx.event("preflight", check=r.name, verdict=r.verdict.value, measured=r.measured,
                  limit=r.limit, hint=r.hint)
    return results
