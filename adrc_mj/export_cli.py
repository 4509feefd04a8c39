"""``adrc-mj export``: a tuned ADRC as C99 source (:func:`adrc_mj.kernel.export.to_c`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from adrc_mj.io.cliformat import HelpFormatter

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Add the ``export`` subcommand to the subparsers ``sub`` of :mod:`adrc_mj.cli`."""
    p = sub.add_parser(
        "export", help="write an ADRC as C99 source (NAME.h, NAME.c)",
        description="Write the discrete ADRC of these parameters as C99 source: a state "
        "struct, NAME_init / NAME_reset / NAME_step, gains as hex-float constants, no "
        "allocation. Compiled with -ffp-contract=off and without fast-math, the double "
        "version computes the Python controller's u bit for bit.",
        formatter_class=HelpFormatter)
    p.add_argument("--structure", default="eADRC",
                   help="case label: oADRC-A, oADRC-A1, ..., oADRC-B, eADRC")
    p.add_argument("--order", type=int, required=True, help="ADRC order n (1, 2, ...)")
    p.add_argument("--b0", type=float, required=True,
                   help="high-frequency gain estimate b0 (units of y^(n) per unit of u)")
    p.add_argument("--omega-cl", type=float, required=True,
                   help="closed-loop bandwidth omega_cl (rad/s)")
    p.add_argument("--k-eso", type=float, required=True,
                   help="observer bandwidth factor k_ESO (observer poles at k_eso*omega_cl)")
    p.add_argument("--ts", type=float, default=1e-3, help="sample time (s)")
    p.add_argument("--observer", choices=("current", "predictive"), default="current",
                   help="discrete ESO: current (corrects with y[k] before u[k]) or "
                   "predictive (u[k] from the estimate of the previous sample)")
    p.add_argument("--u-min", type=float, default=-math.inf,
                   help="lower limit of u (units of u; -inf: none)")
    p.add_argument("--u-max", type=float, default=math.inf,
                   help="upper limit of u (units of u; inf: none)")
    p.add_argument("--rate-limit", type=float, default=math.inf,
                   help="largest rate of change of u (units of u per second; inf: none)")
    p.add_argument("--form", choices=("positional", "incremental"), default="positional",
                   help="u from the ESO state (positional) or u[k] = u[k-1] + du[k] "
                   "(incremental, windup-free under limits)")
    p.add_argument("--name", default="adrc", help="C identifier prefix and file name")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="C floating-point type of the state and the arithmetic (float: "
                   "equal to the step in numpy.float32)")
    p.add_argument("--out", type=Path, default=Path("."), metavar="DIR",
                   help="output folder of NAME.h and NAME.c")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Export the controller of ``args``; print the files written."""
    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.kernel.export import MAX_ORDER, to_c
    from adrc_mj.core.validation import integer

    integer("--order", args.order, 1, MAX_ORDER)  # before the design, which blames the gains
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out must be a folder, but {str(args.out)!r} is a file")
    design = ADRCDesign.from_label(args.structure, args.order, args.b0, args.omega_cl,
                                   args.k_eso, args.ts, observer=args.observer,
                                   u_min=args.u_min, u_max=args.u_max,
                                   rate_limit=args.rate_limit, form=args.form)
    paths = to_c(design, args.name, args.out, precision=args.precision)
    print(f"wrote {', '.join(str(p) for p in paths)} ({design.label}, {args.precision})")
    return 0
