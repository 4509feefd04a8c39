"""``adrc-mj sweep SPEC.toml --out DIR``: the command line of a study."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from adrc_mj.io.cliformat import HelpFormatter, add_quiet

__all__ = ["add_parser", "add_executor_options", "run"]

_EPILOG = """\
spec format (TOML; every key is documented in adrc_mj.studies.sweep.spec):

  [study]                      name, plant (a model: GP1 GP2 GP3 dc_motor two_mass
                               two_mass_vertical), duration (s), ts (s), seed (master seed),
                               chunk_size (runs per chunk), output, keep (run indices whose
                               trajectories are written to DIR/trajectories/)
  [fixed]                      "group.name" = value, for every run
  [grid]                       "group.name" = [values] or {log|linear = [start, stop, count]};
                               the runs are the cartesian product (last axis fastest)
  [random]                     samples = K draws per grid point of
                               "group.name" = {uniform|loguniform = [low, high]} or
                               {choice = [...]}, optionally integer = true, scale = "nominal"
  [disturbance.KIND]           KEY = value: a load model, sensor fault or plant change on
                               every run (the values not swept; lists for amp, harmonics,
                               phase, levels)

parameters:
  controller.structure         oADRC-A, oADRC-A1, ..., oADRC-B, eADRC or PID
  controller.order, .omega_cl (rad/s), .k_eso, .b0, .observer
                               default: the model's tuning rule (adrc_mj.studies.registry)
  controller.kp, .ki, .kd, .derivative_filter_tau
                               PID gains (structure PID; default: the rule's); a PID run's
                               omega_cl frequency-scales them by omega_cl / the rule's
  plant.gain_ratio             b / b0: the plant receives gain_ratio * u (amplifier error)
  plant.load_inertia (kg m^2), .shaft_stiffness (N m/rad), .shaft_damping (N m s/rad),
  .friction (N m), .motor_damping (N m s/rad), .resistance (ohm)   MuJoCo models only
  scenario.seed, .step, .load, .load_time (s), .noise_std, .noise_start (s),
  .encoder_counts
  disturbance.KIND.KEY         the keys of compare --loads / --sensor (d: N m on MuJoCo,
                               units of u on LTI): ou .std (d) .tau (s) .mean (d) .dt (s);
                               sine .freq (Hz) .amp (d) .harmonics .phase (rad) .offset (d);
                               ramp .slope (d/s) .start .end (s); random-steps .rate (1/s)
                               .levels ("LOW..HIGH", d) .start (s); cogging .amp (d) .per_rev
                               .harmonics .phase (rad) .output; outliers .rate (1/s) .std;
                               dropouts .rate (1/s) .length (s); plant_change .parameter
                               .value .time (s) .relative (MuJoCo models)

Each run's random stream is numpy.random.SeedSequence(seed, spawn_key=(run, ...)): results
do not depend on the chunking or the executor. Status: ok, diverged (a value became
non-finite) or unstable (finite, but the linear loop at the run's parameters grows faster
than 1e-3 /s, column linear_growth in 1/s; or the error envelope grows beyond the steps'
responses or u oscillates between its limits at the end: adrc_mj.studies.sweep.metrics). Outputs in
DIR: results.parquet (one row per run: parameters, metrics, status; the spec, the package
version and the resolved default tuning in its metadata, each metric's unit in its field's),
chunks/ and manifest.json (a
killed study started again with the same DIR continues from its completed chunks; a chunk
file that is not this study's chunk, whole, is recomputed and named on stderr). Limits
(adrc_mj.core.limits): 10^7 runs per study, 10^7 samples per run.

examples: scripts/sweeps/b0_gp2.toml, scripts/sweeps/two_mass_mc.toml,
scripts/sweeps/two_mass_ou.toml
"""


def add_parser(sub: Any) -> None:
    """Add the ``sweep`` subcommand to the subparsers ``sub`` of :mod:`adrc_mj.cli`."""
    p = sub.add_parser(
        "sweep", help="run a study: a grid and/or Monte Carlo sample of closed loops",
        description="Run every closed loop of the study SPEC.toml on the batch engine "
        "(in-process by default, on N local processes with --workers, or on a Dask cluster "
        "with --scheduler) and write its table to DIR/results.parquet.",
        epilog=_EPILOG, formatter_class=HelpFormatter)
    p.add_argument("spec", type=Path, help="study file (TOML)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder (created; a folder of the same study resumes)")
    add_executor_options(p)
    from adrc_mj.studies.user_model import add_model_options

    add_model_options(p)
    p.add_argument("--output", default=None, metavar="JOINT[:angle|:speed]",
                   help="with --model: the rig's output (replaces the spec's model)")
    p.set_defaults(func=run)


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--workers N | --scheduler ADDR``: where a study runs; ``--quiet`` (also
    ``--no-progress``): no progress bar."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local worker processes, at most 4 per CPU; they end with this "
                       "process (default: in-process)")
    where.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="address of a Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: "
                       "none)")
    add_quiet(p)
    p.add_argument("--no-progress", dest="quiet", action="store_true",
                   help="the same as --quiet")


def run(args: argparse.Namespace) -> int:
    """Run the study of ``args`` and print where its table is."""
    from adrc_mj.studies.sweep import run_study
    from adrc_mj.studies.user_model import rig_options

    spec: Any = args.spec
    rig = rig_options(args)
    if rig is not None:  # a user's MJCF rig instead of the spec's
        import dataclasses

        from adrc_mj.studies.sweep.spec import load_spec

        spec = dataclasses.replace(load_spec(args.spec), plant=rig["file"],
                                   output=rig["output"], model=rig)
    table = run_study(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                      progress=False if args.quiet else None)
    counts = table["status"].value_counts().to_dict() if "status" in table else {}
    summary = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    print(f"wrote {args.out / 'results.parquet'}: {len(table)} runs ({summary})",
          file=sys.stdout)
    return 0
