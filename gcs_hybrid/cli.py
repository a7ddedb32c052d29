"""``gcs-hybrid``: the command line.

    gcs-hybrid sitl [SCENARIO.yaml] [--dry-run] [--force] [--realtime] [--out DIR]
                    [--set key=value ...]          fly the SITL vehicle (simulated time)
    gcs-hybrid fly CONFIG.yaml [--dry-run] [--force] [--out DIR] [--set key=value ...]
                                                                      fly a real vehicle
    gcs-hybrid sim SCENARIO.yaml [--out DIR] [--set key=value ...]    lockstep simulation
    gcs-hybrid check CONFIG.yaml [--set key=value ...]                feasibility (eqs. 7, 59)
    gcs-hybrid sweep SPEC.yaml [--out DIR] [--workers N] [--limit N]  Monte-Carlo sweep

Errors in the input print one line on stderr and exit with status 2 (nothing flown). Before
arming, ``fly`` and ``sitl`` run the GO / NO-GO checks (gcs_hybrid.preflight) and print their
table; ``--dry-run`` stops there (never arms) and exits 0 when all are GO, 1 otherwise. A NO-GO
refuses the flight with 1 and one line naming the checks, unless ``--force`` (the run log records
the checks it overrode; an infeasible configuration stays bad input, 2). A flight that
did not go as planned prints one line on stderr naming why and exits with 3 (a failsafe, or the
vehicle not answering its disarm), 5 (the vehicle taken out of the ground station's hands: a
mode change, a disarm or a reboot it did not ask for, another sender's setpoints) or 128 + the
signal's number (the operator's SIGINT / SIGTERM: 130 / 143); a flight flown as planned whose
run log could not be written to the end (a full disk) exits with 4, its line naming the files
lost; see gcs_hybrid.flight.ending. A run directory (``--out``) that cannot be one is bad input
(2, one line).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs_hybrid.config import Config, load_config, parse_overrides
from gcs_hybrid.errors import GcsError
from gcs_hybrid.reference.feasibility import check_feasibility, require_feasible


def _load(args: argparse.Namespace) -> Config:
    return load_config(args.config, parse_overrides(args.set or []))


def _cmd_check(args: argparse.Namespace) -> int:
    report = check_feasibility(_load(args))
    print(report.format())
    return 0 if report.ok else 1


def _cmd_sim(args: argparse.Namespace) -> int:
    from gcs_hybrid.runlog.run_dir import (
        new_run_dir,
        write_config,
        write_events,
        write_summary,
        write_table,
        writing,
    )
    from gcs_hybrid.runlog.schema import CONTROL
    from gcs_hybrid.sim.lockstep import sim_summary, simulate

    cfg = _load(args)
    require_feasible(cfg)  # before anything is written
    out = new_run_dir(cfg, args.out)
    write_config(out, cfg)
    res = simulate(cfg)
    summary = sim_summary(cfg, CONTROL, res.table, res.jumps, res.mocap_captured,
                          res.mocap_dropped, res.wall_s)
    with writing(out, "the results (control.csv, events.jsonl, summary.json)"):
        write_table(out, CONTROL.columns, res.table)
        write_events(out, res.events)
        write_summary(out, summary)
    _print_summary(summary, out)
    return 0


DEFAULT_SITL_SCENARIO = Path(__file__).resolve().parent.parent / "config" / "scenarios" / \
    "sitl_paper.yaml"


def _cmd_flight(args: argparse.Namespace) -> int:
    from gcs_hybrid.flight.flight import Flight, flight_config
    from gcs_hybrid.flight.sitl import run_sitl
    from gcs_hybrid.runlog.run_dir import new_run_dir

    cfg = _load(args)
    if not args.dry_run:  # a dry run shows it as its feasibility row
        require_feasible(flight_config(cfg))  # before anything is written or armed
    out = new_run_dir(cfg, args.out)
    if args.command == "sitl":
        summary = run_sitl(cfg, out, realtime=args.realtime, dry_run=args.dry_run,
                           force=args.force)
    else:
        summary = asyncio.run(Flight(cfg, out, dry_run=args.dry_run, force=args.force).run())
    ending = summary["ending"]
    if args.dry_run:
        print(f"run directory       {out}")
        if ending["text"] is not None:
            print(f"gcs-hybrid: dry run: {ending['text']}", file=sys.stderr)
        return ending["exit_status"]
    if "converged" in summary:  # the control table has rows
        _print_summary(summary, out)
    for key in ("latency_p50_ms", "latency_p99_ms", "mocap_rate_hz", "missed_frames",
                "realtime_factor"):
        print(f"{key:<19} {summary[key]:.3g}")
    if summary["overridden"]:
        print(f"overridden NO-GO    {', '.join(summary['overridden'])}")
    if ending["text"] is not None:
        print(f"gcs-hybrid: {ending['text']}", file=sys.stderr)
    return ending["exit_status"]


def _print_summary(s: dict, out: object) -> None:
    err = ", ".join(f"{1000 * e:.1f}" for e in s["max_abs_err_after_10s_m"])
    print(f"run directory       {out}")
    print(f"level / h0          {s['level']} / {s['h0']:+d}")
    print(f"converged           {'yes' if s['converged'] else 'NO'}")
    print(f"max |error| > 10 s  [{err}] mm (x, y, z); paper: < 100 mm")
    print(f"rms error > 10 s    {1000 * s['rms_err_after_10s_m']:.1f} mm")
    print(f"jumps of h          {s['jumps']}")
    print(f"yaw travel 0-10 s   {s['yaw_travel_deg']:+.1f} deg")
    print(f"thrust command      {s['thrust_cmd_min_N']:.3f} .. {s['thrust_cmd_max_N']:.3f} N")
    rt = f" ({s['realtime_factor']:.0f}x real time)" if "realtime_factor" in s else ""
    print(f"wall time           {s['wall_s']:.2f} s{rt}")


def _add_review(sub: argparse._SubParsersAction) -> None:
    """``review``: the log review (``gcs_hybrid.review.command``)."""
    from gcs_hybrid.review.command import configure

    configure(sub.add_parser("review", help="review run directories and tlogs: table, "
                                            "figures, --json, --html"))


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    """``sweep``: a Monte-Carlo sweep of lockstep flights (``gcs_hybrid.study.command``)."""
    from gcs_hybrid.study.command import configure

    configure(sub.add_parser("sweep", help="fly a sweep spec's flights in chunks (resumable), "
                                           "in this process or on Dask"))


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gcs-hybrid", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    sitl = sub.add_parser("sitl", help="fly the simulated vehicle over UDP MAVLink (main job)")
    sitl.add_argument("config", nargs="?", default=str(DEFAULT_SITL_SCENARIO),
                      help="scenario YAML (default: the paper's experiment, "
                           "config/scenarios/sitl_paper.yaml)")
    sitl.add_argument("--realtime", action="store_true",
                      help="fly on the wall clock, as a real flight does (for rehearsing a real "
                           "setup and measuring latencies); default: in simulated time, in "
                           "lockstep with the vehicle, the same every run")
    fly = sub.add_parser("fly", help="fly a real vehicle (link and mocap from the config)")
    fly.add_argument("config", help="flight config YAML")
    for p in (sitl, fly):
        p.add_argument("--out", help="run directory (default: logs/<name>-<UTC time>)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a config key, e.g. --set controller.h0=-1")
        p.add_argument("--dry-run", action="store_true",
                       help="open the link and the mocap, run the GO / NO-GO checks, never arm "
                            "(exit 0: all GO, 1: a NO-GO)")
        p.add_argument("--force", action="store_true",
                       help="arm despite a NO-GO (the run log records the checks overridden)")
        p.set_defaults(func=_cmd_flight)
    sim = sub.add_parser("sim", help="lockstep simulation of a scenario")
    sim.add_argument("config", help="scenario YAML (config/scenarios/...)")
    sim.add_argument("--out", help="run directory (default: logs/<name>-<UTC time>)")
    sim.add_argument("--set", action="append", metavar="KEY=VALUE",
                     help="override a config key, e.g. --set controller.h0=-1")
    sim.set_defaults(func=_cmd_sim)
    chk = sub.add_parser("check", help="feasibility check of Assumption 1 (eq. 7) and eq. (59)")
    chk.add_argument("config")
    chk.add_argument("--set", action="append", metavar="KEY=VALUE")
    chk.set_defaults(func=_cmd_check)
    _add_review(sub)
    _add_sweep(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except GcsError as exc:  # bad input or a refused operation: one line; a bug shows its traceback
        print(f"gcs-hybrid: {exc}", file=sys.stderr)
        return exc.exit_status


if __name__ == "__main__":
    sys.exit(main())
