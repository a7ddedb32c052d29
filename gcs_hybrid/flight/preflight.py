"""The pre-flight GO / NO-GO checks, before anything is armed (and all of ``--dry-run``): the
window observed (:class:`gcs_hybrid.preflight.observe.Observer`), every check judged
(:func:`gcs_hybrid.preflight.evaluate.evaluate`, off the event loop: ``Clock.offload``), the
table printed, each row logged as a ``preflight`` event; then the flight refused on a NO-GO
(:class:`NoGoError`, exit status 1) unless forced, the checks forced logged as an ``override``
event, or the dry run's summary."""

from __future__ import annotations

from typing import Any

from gcs_hybrid.errors import LinkError, NoGoError
from gcs_hybrid.flight.context import Connections, Context
from gcs_hybrid.mocap.pipeline import PoseFrame
from gcs_hybrid.preflight.evaluate import evaluate
from gcs_hybrid.preflight.observe import Observer
from gcs_hybrid.preflight.verdict import CheckResult, no_go, table


async def preflight_checks(ctx: Context, conn: Connections, frames: list[PoseFrame],
                           dry_run: bool) -> list[CheckResult]:
    """Observe (``flight.dry_run_s`` in a dry run, else ``flight.preflight_s``), judge, print
    and log; the rows (``frames``: the list the mocap pump fills)."""
    fl = ctx.cfg.flight
    obs = await Observer(ctx, conn, frames, fl.dry_run_s if dry_run else fl.preflight_s).observe()
    # Judging takes tenths of a second (seconds on a busy machine): off the loop, which reads the
    # link and the mocap meanwhile.
    results = await ctx.clock.offload(evaluate, obs, ctx.cfg)
    ctx.say(table(results))
    for r in results:
        ctx.event("preflight", check=r.name, verdict=r.verdict.value, measured=r.measured,
                  limit=r.limit, hint=r.hint)
    return results


def go_or_refuse(ctx: Context, checks: list[CheckResult], force: bool) -> list[str]:
    """The NO-GO checks ``force`` overrides (logged, and said); NoGoError without it. A vehicle
    not heard at all is the LinkError it was (status 2): no force arms it."""
    failed = no_go(checks)
    if "heartbeat" in failed:
        link = ctx.cfg.link
        raise LinkError(f"no HEARTBEAT from system {link.target_system} on {link.url} within "
                        f"{link.connect_timeout_s:g} s: not armed")
    if failed and not force:
        raise NoGoError(f"NO-GO: {', '.join(failed)}: not armed (see the table; --force arms "
                        f"anyway)")
    if failed:
        ctx.event("override", checks=failed)
        ctx.say(f"--force: arming despite NO-GO: {', '.join(failed)}")
    return failed


def dry_run_summary(checks: list[CheckResult]) -> dict[str, Any]:
    """The summary of a dry run: its rows and its ending (0: all GO; NoGoError's status and a
    line naming the NO-GO checks otherwise)."""
    failed = no_go(checks)
    text = f"NO-GO: {', '.join(failed)}" if failed else None
    return {"dry_run": True, "checks": [c.to_dict() for c in checks], "no_go": failed,
            "ending": {"exit_status": NoGoError.exit_status if failed else 0, "text": text}}
