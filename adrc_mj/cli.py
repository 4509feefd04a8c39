"""Command line: ``adrc-mj compare`` (the main job) and the other experiments."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from adrc_mj import compare

_DEFAULTS = compare.CompareConfig()


def _add_compare(sub):
    p = sub.add_parser("compare", help="run oADRC and eADRC structures on one plant and "
                       "scenario and print the metrics table",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--plant", default=_DEFAULTS.plant, choices=("GP1", "GP2", "GP3"),
                   help="plant (the paper's test plants)")
    p.add_argument("--structures", nargs="+", default=list(_DEFAULTS.structures),
                   help="case labels: oADRC-A, oADRC-A1.., oADRC-B, eADRC")
    p.add_argument("--omega-cl", type=float, default=_DEFAULTS.omega_cl,
                   help="closed-loop bandwidth omega_cl (rad/s)")
    p.add_argument("--k-eso", type=float, default=_DEFAULTS.k_eso,
                   help="observer bandwidth factor k_ESO (observer poles at -k_eso*omega_cl)")
    p.add_argument("--b0", type=float, default=_DEFAULTS.b0, help="high-frequency gain b0")
    p.add_argument("--ts", type=float, default=_DEFAULTS.ts, help="sample period (s)")
    p.add_argument("--duration", type=float, default=_DEFAULTS.duration, help="run length (s)")
    p.add_argument("--disturbance", type=float, default=_DEFAULTS.disturbance,
                   help="size of the input disturbance step (units of u)")
    p.add_argument("--disturbance-time", type=float, default=_DEFAULTS.disturbance_time,
                   help="time of the disturbance step (s)")
    p.add_argument("--noise-std", type=float, default=_DEFAULTS.noise_std,
                   help="std of the Gaussian measurement noise (units of y)")
    p.add_argument("--noise-start", type=float, default=_DEFAULTS.noise_start,
                   help="time from which noise is added (s)")
    p.add_argument("--resolution", type=float, default=_DEFAULTS.resolution,
                   help="sensor quantization step (units of y), 0 = off")
    p.add_argument("--seed", type=int, default=_DEFAULTS.seed, help="seed of the noise")
    p.set_defaults(func=_compare)


def _compare(args):
    fields = {f.name for f in dataclasses.fields(compare.CompareConfig)}
    values = {k: v for k, v in vars(args).items() if k in fields}
    values["structures"] = tuple(values["structures"])
    config = compare.CompareConfig(**values)
    result = compare.run(config)
    print(f"plant {config.plant}, omega_cl = {config.omega_cl} rad/s, k_eso = {config.k_eso}, "
          f"b0 = {config.b0}, ts = {config.ts} s, seed = {config.seed}")
    print(compare.format_table(result.metrics))
    return 0


def main(argv=None):
    """Entry point of the ``adrc-mj`` console script."""
    parser = argparse.ArgumentParser(prog="adrc-mj", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_compare(sub)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"adrc-mj {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
