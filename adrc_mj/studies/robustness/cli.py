"""``adrc-mj robustness --out DIR``: the command line of the robustness study."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from adrc_mj.io.cliformat import HelpFormatter
from adrc_mj.studies.sweep.cli import add_executor_options

__all__ = ["add_parser", "run"]

_EPILOG = """\
studies (each controller tuned once on the nominal plant by the model's rule):
  b0 mismatch   b/b0 from 0.1 to 10 (21 log points; the plant receives (b/b0) u) against
                omega_cl from a quarter of the rule's up to where the nominal loop's margins
                vanish, for oADRC-A, oADRC-B, eADRC and PID on GP2, two_mass and dc_motor
  Monte Carlo   --draws per structure on two_mass and dc_motor: load inertia +-50 %, shaft
                stiffness +-30 %, Coulomb friction 0..3x, motor resistance +-20 %, encoder
                1024..65536 counts and noise std 0.01..10x (log-uniform)
  scenario      3 s: reference step at 0 s, load step at 1.5 s, sensor noise from 2.25 s
  --model       a user's MJCF rig instead: the b0 mismatch map of the four structures on it
                (each tuned by the assistant on its FD linear model; ts = 1 ms or the MJCF's
                timestep if longer; the same verdict: linear growth rate + tail rule); no
                Monte Carlo (it draws the bundled rigs' named plant parameters)

outputs in DIR: results.parquet, summary.md, figures/*.png, worst.rrd, sweeps/ (the
resumable sweeps: a killed study started again with the same options continues).
"""


def add_parser(sub: Any) -> None:
    """Add the ``robustness`` subcommand to the subparsers ``sub`` of :mod:`adrc_mj.cli`."""
    p = sub.add_parser(
        "robustness", help="robustness study: b0 mismatch, plant uncertainty, sensor quality",
        description="Run the robustness study of oADRC-A, oADRC-B, eADRC and PID on the "
        "sweep engine and write its table, claims, figures and worst-run recording to DIR.",
        epilog=_EPILOG, formatter_class=HelpFormatter)
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--draws", type=int, default=250, metavar="N",
                   help="Monte Carlo draws per structure and plant")
    p.add_argument("--quick", action="store_true",
                   help="a reduced study (coarser grids, at most 6 draws)")
    add_executor_options(p)
    from adrc_mj.studies.user_model import add_model_options

    add_model_options(p)
    p.add_argument("--output", default=None, metavar="JOINT[:angle|:speed]",
                   help="with --model: the rig's output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the study of ``args`` and print where its outputs are."""
    from adrc_mj.studies.robustness.run import run_robustness
    from adrc_mj.studies.user_model import rig_options

    rig = rig_options(args)
    start = time.perf_counter()
    outcome = run_robustness(args.out, draws=args.draws, quick=args.quick,
                             workers=args.workers, scheduler=args.scheduler,
                             progress=False if args.quiet else None, rig=rig)
    counts = outcome.table["status"].value_counts().to_dict()
    summary = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    print(f"wrote {args.out}: {len(outcome.table)} runs ({summary}) in "
          f"{time.perf_counter() - start:.0f} s; see {outcome.paths['summary']}",
          file=sys.stdout)
    return 0
