"""``adrc-mj excite`` and ``adrc-mj identify``: an excitation plan, and a log to a twin."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from adrc_mj.io.cliformat import HelpFormatter

__all__ = ["add_parsers"]

_PARAMS = ("inertia, motor_inertia, stiffness, shaft_damping (two-mass), friction, damping, "
           "resistance, gain, delay")


def add_parsers(sub: Any) -> None:
    """Add ``excite`` and ``identify`` to the subparsers ``sub`` of :mod:`adrc_mj.cli`."""
    p = sub.add_parser(
        "excite", help="an excitation plan for an identification test (CSV + preview)",
        description="Write an open-loop test input for a rig: a multisine (or PRBS) over a "
        "band around the rig's characteristic frequency (default [f_c/10, 3 f_c], f_c its "
        "linear model's lightest resonance or fastest pole) within the amplifier's range, "
        "and steps at +-2, 4, 8 times the breakaway voltage for Coulomb friction, after a "
        "short rest. Also runs it on the simulated rig and writes what the log will look "
        "like: PLAN.preview.csv (a log identify reads) and PLAN.png.",
        formatter_class=HelpFormatter)
    p.add_argument("--model", default="two_mass",
                   help="bundled model name or MJCF file of the rig")
    p.add_argument("--out", type=Path, required=True, help="plan CSV (columns t [s], u [V])")
    p.add_argument("--duration", type=float, default=20.0, help="length (s)")
    p.add_argument("--ts", type=float, default=1e-3, help="sample period (s)")
    p.add_argument("--signal", choices=("multisine", "prbs"), default="multisine",
                   help="broadband part of the test input: multisine or PRBS")
    p.add_argument("--band", type=float, nargs=2, default=None, metavar=("F_LO", "F_HI"),
                   help="frequency band (Hz); default around the rig's f_c")
    p.add_argument("--amplitude", type=float, default=None,
                   help="peak of the broadband part (V); default 30%% of the ctrlrange")
    p.add_argument("--seed", type=int, default=0, help="PRBS and preview-noise seed")
    p.set_defaults(func=_excite)

    q = sub.add_parser(
        "identify", help="fit rig parameters to a measured log: calibrated MJCF and report",
        description="Fit the chosen parameters of the rig's MJCF model to a log (CSV or "
        "Parquet with columns t, u and encoder angles named like the model's jointpos "
        "sensors, units in the header 'name [unit]' or a LOG.json sidecar; or a recording "
        ".rrd of this project) on mujoco.sysid; fit on the first --fit-fraction of the log, "
        "score on the rest. Writes DIR/calibrated.xml, result.json, summary.md, fit.png, "
        "fit.rrd. Parameters the data cannot determine (interval wider than "
        "+-max-halfwidth of the value, at a bound, or |correlation| > --max-correlation) "
        "are named and left at the model's values; a pair correlated beyond the limit is "
        "judged through its identifiable combination (e.g. sqrt(stiffness / inertia), the "
        "load's anti-resonance) and the better determined member. The fitted delay goes on "
        "the actuator (MuJoCo's delay), so 'tune --model DIR/calibrated.xml' tunes with it.",
        formatter_class=HelpFormatter)
    q.add_argument("log", type=Path, help="the measured log (.csv, .parquet, .rrd)")
    q.add_argument("--model", required=True, help="bundled model name or MJCF file")
    q.add_argument("--params", required=True,
                   help=f"comma-separated parameters to fit: {_PARAMS}")
    q.add_argument("--out", type=Path, required=True, help="output folder")
    q.add_argument("--run", default=None, help="run label (a recording with several)")
    q.add_argument("--output", default=None,
                   help="controlled output for b0 and the linear model (default load_angle "
                   "or angle)")
    q.add_argument("--fit-fraction", type=float, default=0.7,
                   help="fraction of the log (from its start) fitted; the rest is held out")
    q.add_argument("--level", type=float, default=0.95,
                   help="confidence level of the intervals (a probability)")
    q.add_argument("--max-halfwidth", type=float, default=0.25,
                   help="largest interval half-width, as a fraction of the value, of an "
                   "identified parameter")
    q.add_argument("--max-correlation", type=float, default=0.95,
                   help="largest |correlation| of an identified parameter with another; a "
                   "pair above it is judged through its identifiable combination")
    q.add_argument("--max-iters", type=int, default=50, help="optimiser iterations")
    q.set_defaults(func=_identify)


def _excite(args: argparse.Namespace) -> int:
    from adrc_mj.identification.preview import write_plan

    paths = write_plan(args.model, args.out, duration=args.duration, ts=args.ts,
                       signal=args.signal, band=args.band, amplitude=args.amplitude,
                       seed=args.seed)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from adrc_mj.core.atomic import check_dir_replaceable
    from adrc_mj.identification.fit import identify
    from adrc_mj.identification.logs import load_log
    from adrc_mj.identification.report import write_report

    check_dir_replaceable(args.out, "--out", kind="identify")
    log = load_log(args.log, run=args.run)
    params = [p.strip() for p in args.params.split(",") if p.strip()]
    result = identify(log, model=args.model, params=params, fit_fraction=args.fit_fraction,
                      level=args.level, max_halfwidth=args.max_halfwidth,
                      max_correlation=args.max_correlation, max_iters=args.max_iters)
    twin = write_report(result, args.out, output=args.output)
    for e in result.estimates:
        status = "identified" if e.identified else f"NOT identified ({e.reason})"
        print(f"{e.name:14s} {e.value:12.6g} {e.unit:10s} +- {e.half_width:.3g} "
              f"({result.level:.0%}), model {e.nominal:.6g}: {status}")
    print("held-out NRMSE: " + json.dumps({k: round(v, 5)
                                           for k, v in result.nrmse_holdout.items()}))
    print(f"b0 = {twin['b0']:.6g} ({twin['output']}), delay {twin['delay']:.4g} s; wrote "
          f"{args.out}/ (calibrated.xml, summary.md, fit.png, fit.rrd, result.json)")
    return 0
