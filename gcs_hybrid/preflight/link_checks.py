"""The link's checks: the vehicle's HEARTBEAT, signing as configured, the TIMESYNC round trip,
and the link budget at the configured rates against the measured downlink (pure)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from gcs_hybrid.config import Config
from gcs_hybrid.mavlink.budget import downlink_Bps, link_budget
from gcs_hybrid.preflight.observations import LinkSeen
from gcs_hybrid.preflight.verdict import CheckResult, judge

#: Frame rejections that say the two ends disagree on the signing key or its use.
SIGNING_REASONS = ("bad_signature", "replayed", "stale_timestamp")


def enum_label(kind: str, value: int) -> str:
    """The name of pymavlink enum ``kind``'s ``value`` without its prefix (the number if none)."""
    entry = mavlink.enums[kind].get(value)
    return str(value) if entry is None else entry.name.removeprefix(f"{kind}_")


def heartbeat_check(link: LinkSeen, cfg: Config) -> CheckResult:
    """GO when the vehicle's HEARTBEAT was heard: its type, autopilot and mode."""
    limit = f"heard from system {cfg.link.target_system} within {cfg.link.connect_timeout_s:g} s"
    hb = link.heartbeat
    if hb is None:
        foreign = link.rejected.get("foreign", 0)
        others = f" ({foreign} messages from other systems)" if foreign else ""
        return CheckResult("heartbeat", judge(False), f"not heard{others}", limit,
                           f"is the vehicle on {cfg.link.url} (link.url) as system "
                           f"{cfg.link.target_system} (link.target_system)?")
    measured = (f"{enum_label('MAV_TYPE', hb.type)} {enum_label('MAV_AUTOPILOT', hb.autopilot)} "
                f"{hb.mode}, {hb.count} heard")
    return CheckResult("heartbeat", judge(True), measured, limit)


def signing_check(link: LinkSeen, cfg: Config) -> CheckResult:
    """Signing as configured: with a key, the vehicle's messages came signed with it (none
    rejected for their signature); without one, nothing to check."""
    bad = {r: link.rejected.get(r, 0) for r in SIGNING_REASONS if link.rejected.get(r, 0)}
    if not link.signing:
        return CheckResult("signing", judge(True), "off", "as configured (link.signing_key_file "
                           "not set)")
    counts = ", ".join(f"{r} {n}" for r, n in bad.items()) or "none rejected"
    heard = link.heartbeat is not None
    return CheckResult("signing", judge(heard and not bad),
                       f"on: {'vehicle heard' if heard else 'vehicle not heard'}, {counts}",
                       "every message signed with link.signing_key_file",
                       "the vehicle signs with another key, or not at all "
                       "(link.signing_key_file, plant.signing_key_file)")


def timesync_check(link: LinkSeen, cfg: Config) -> CheckResult:
    """The median TIMESYNC round trip at most ``link.max_rtt_s``."""
    limit = f"<= {1e3 * cfg.link.max_rtt_s:.0f} ms (link.max_rtt_s)"
    if link.rtt_s is None:
        return CheckResult("timesync", judge(False), "no answer", limit,
                           "the vehicle does not answer TIMESYNC: its time stamps cannot be "
                           "placed on the ground station's clock")
    return CheckResult("timesync", judge(link.rtt_s <= cfg.link.max_rtt_s),
                       f"round trip {1e3 * link.rtt_s:.1f} ms (median of {link.exchanges})", limit,
                       "a slow or congested link (link.url, the radio's rate)")


def budget_check(link: LinkSeen, cfg: Config) -> CheckResult:
    """The configured rates' uplink plus the measured downlink within the radio's capacity
    (:func:`gcs_hybrid.mavlink.budget.link_budget`); over ``link.budget_margin`` is still GO."""
    down = downlink_Bps(link.received, link.budget_s, link.signing) if link.budget_s > 0 else 0.0
    budget = link_budget(cfg, down)
    measured = f"{budget.uplink_Bps:.0f} B/s up + {budget.downlink_Bps:.0f} B/s down"
    if budget.capacity_Bps is None:
        return CheckResult("link_budget", judge(True), measured, "not a radio: no limit")
    measured += f" = {100 * budget.load:.0f}%"
    limit = (f"<= 100% of the radio's {budget.capacity_Bps:.0f} B/s "
             f"(margin {100 * budget.margin:.0f}%)")
    hint = ("the radio cannot carry the stream: a faster radio (link.url's baud), a lower "
            "controller.rate_hz or fewer vehicle streams")
    if budget.verdict == "warn":
        measured += " (over the margin)"
    return CheckResult("link_budget", judge(budget.verdict != "refuse"), measured, limit, hint)


LINK_CHECKS = (heartbeat_check, signing_check, timesync_check, budget_check)
