"""Command line of adrc-mj.

``adrc-mj compare`` runs the main comparison (oADRC and eADRC on a MuJoCo plant under load
steps and sensor noise, logged to rerun); ``adrc-mj replay FILE.rrd`` opens a recording;
``adrc-mj paper --out DIR`` reproduces the paper's figures and numbers.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

from adrc_mj.compare import PLANTS, CompareConfig

def _add_compare(sub):
    p = sub.add_parser(
        "compare", help="compare oADRC and eADRC structures on one plant and scenario",
        description="Run ADRC structures on the identical scenario (and each on its "
        "noise-free twin), print the metrics table, write it as JSON and CSV, log every run "
        "to one rerun recording and draw a PNG. Defaults (None below) depend on the plant: "
        "for the MuJoCo plants a 1 rad step at 0 s and back at 10 s (filter 1/(0.3 s+1)^n), "
        "a load step of 0.05 N m (DC motor 0.2 N m) at 5 s removed at 15 s, encoder noise "
        "std 2e-4 rad and 4096-count quantization from 0 s, 20 s, the order-2 default tuning "
        "of adrc_mj.policies.default_tuning; for GP1-GP3 the paper's Fig. 8 setting.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--plant", default=CompareConfig.plant, choices=tuple(PLANTS),
                   help="plant: MuJoCo models or the paper's LTI plants")
    p.add_argument("--output", default=None,
                   help="controlled output: load_angle, motor_angle (two-mass), angle, speed "
                   "(DC motor); rad or rad/s")
    p.add_argument("--structures", nargs="+", default=list(CompareConfig.structures),
                   help="case labels: oADRC-A, oADRC-A1 ..., oADRC-B, eADRC; PID adds the "
                   "PID baseline (MuJoCo plants)")
    p.add_argument("--ref-derivatives", type=int, nargs="+", default=None, metavar="M",
                   help="run oADRC with M reference derivatives (0 = case A, order = case B) "
                   "instead of the oADRC labels in --structures")
    p.add_argument("--order", type=int, default=None,
                   help="ADRC order n (MuJoCo default 2; 4 is the envs' two-mass tuning)")
    p.add_argument("--omega-cl", type=float, default=None,
                   help="closed-loop bandwidth omega_cl (rad/s)")
    p.add_argument("--k-eso", type=float, default=None,
                   help="observer bandwidth factor k_ESO (observer poles at k_eso*omega_cl)")
    p.add_argument("--b0", type=float, default=None,
                   help="high-frequency gain b0 ((output unit)/s^n per V)")
    p.add_argument("--ts", type=float, default=1e-3, help="control period (s)")
    p.add_argument("--duration", type=float, default=None, help="run length (s)")
    p.add_argument("--steps", default=None, metavar="T:LEVEL,...",
                   help="reference steps as time (s):level (output unit) pairs, e.g. 0:1,10:0")
    p.add_argument("--step-tau", type=float, default=None,
                   help="time constant of the reference filter 1/(tau s + 1)^n (s)")
    p.add_argument("--loads", default=None, metavar="T:TORQUE,...",
                   help="load steps as time (s):increment pairs (N m on MuJoCo plants, units "
                   "of u at the input of LTI plants), e.g. 5:0.05,15:-0.05; '' for none")
    p.add_argument("--noise-std", type=float, default=None,
                   help="std of the Gaussian sensor noise (output unit)")
    p.add_argument("--noise-start", type=float, default=None, help="noise starts here (s)")
    p.add_argument("--resolution", type=float, default=None,
                   help="sensor quantization step (output unit), 0 = off")
    p.add_argument("--encoder-counts", type=int, default=None,
                   help="quantization as encoder counts per revolution (overrides "
                   "--resolution)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--allow-unstable", action="store_true",
                   help="simulate even if the loop is unstable on the plant's linear model")
    p.add_argument("--rrd", type=Path, default=Path("runs/compare.rrd"),
                   help="rerun recording to write")
    p.add_argument("--png", type=Path, default=Path("runs/compare.png"), help="figure")
    p.add_argument("--json", type=Path, default=Path("runs/compare.json"),
                   help="metrics with configuration (JSON)")
    p.add_argument("--csv", type=Path, default=Path("runs/compare.csv"), help="metrics (CSV)")
    p.set_defaults(func=_compare)


def _pairs(text, name):
    if text is None:
        return None, None
    try:
        pairs = [item.split(":") for item in text.split(",") if item.strip()]
        times, values = zip(*((float(a), float(b)) for a, b in pairs)) if pairs else ((), ())
    except ValueError:
        raise ValueError(f"{name} must be time:value pairs separated by commas, got {text!r}")
    return tuple(times), tuple(values)


def _compare_config(args):
    import dataclasses

    from adrc_mj.controllers import case_label

    step_times, step_levels = _pairs(args.steps, "--steps")
    load_times, loads = _pairs(args.loads, "--loads")
    resolution = args.resolution
    if args.encoder_counts is not None:
        if args.encoder_counts < 1:
            raise ValueError(f"--encoder-counts must be >= 1, got {args.encoder_counts}")
        resolution = 2 * math.pi / args.encoder_counts
    config = CompareConfig(
        plant=args.plant, output=args.output, structures=tuple(args.structures),
        order=args.order, omega_cl=args.omega_cl, k_eso=args.k_eso, b0=args.b0, ts=args.ts,
        duration=args.duration, step_times=step_times, step_levels=step_levels,
        step_tau=args.step_tau, load_times=load_times, loads=loads, noise_std=args.noise_std,
        noise_start=args.noise_start, resolution=resolution, seed=args.seed)
    if args.ref_derivatives is None:
        return config
    # the oADRC cases by their number of reference derivatives, at the config's order
    others = tuple(s for s in config.structures if not s.startswith("oADRC"))
    cases = tuple(case_label("output", config.order, m) for m in args.ref_derivatives)
    return dataclasses.replace(config, structures=cases + others)


def _check_output_files(*paths):
    """Report an output path that cannot be written before anything is simulated."""
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise ValueError(f"output path {str(path)!r} is a directory")
        if not os.access(path.parent, os.W_OK):
            raise ValueError(f"output path {str(path)!r} cannot be written")


def _compare(args):
    from tqdm import tqdm

    from adrc_mj import compare

    config = _compare_config(args)
    _check_output_files(args.png, args.json, args.csv)
    with compare.recorder_for(config, args.rrd) as recorder, \
            tqdm(total=2 * len(config.structures), desc="simulating", unit="run",
                 disable=None, file=sys.stderr) as bar:
        result = compare.run(config, recorder=recorder, progress=lambda label: bar.update(),
                             allow_unstable=args.allow_unstable)
    compare.write_outputs(result, json_path=args.json, csv_path=args.csv)
    compare.plot(result, args.png)
    print(f"plant {config.plant} ({config.output}), order {config.order}, "
          f"omega_cl = {config.omega_cl:.4g} rad/s, k_eso = {config.k_eso:.4g}, "
          f"b0 = {config.b0:.4g}, ts = {config.ts} s, seed = {config.seed}")
    if result.margins is not None:
        m = result.margins
        print(f"linear-model loop: gain margin {m['gain_margin']:.3g}, phase margin "
              f"{m['phase_margin_deg']:.3g} deg, {'stable' if m['stable'] else 'UNSTABLE'}")
    print(compare.format_table(result.metrics))
    print(f"\nrecording: {args.rrd}  (open it: adrc-mj replay {args.rrd})")
    print(f"figure:    {args.png}\nmetrics:   {args.json}, {args.csv}")
    return 0


def _add_replay(sub):
    p = sub.add_parser("replay", help="open a recording in the rerun viewer",
                       description="Open FILE.rrd in the native rerun viewer where a display "
                       "exists; otherwise serve the web viewer on 127.0.0.1 only and print "
                       "its address.")
    p.add_argument("file", type=Path, help="recording (.rrd)")
    p.add_argument("--web", action="store_true", help="use the web viewer even with a display")
    p.add_argument("--port", type=int, default=9090, help="port of the web viewer (HTTP)")
    p.set_defaults(func=_replay)


def viewer_command(path, *, display, web=False, port=9090):
    """The rerun command that shows ``path``: native with a display, else the web viewer
    bound to 127.0.0.1 (rerun binds 0.0.0.0 unless told ``--bind``)."""
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if display and not web:
        return [exe, str(path)]
    return [exe, "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port),
            str(path)]


def _replay(args):
    from adrc_mj import recording

    runs = recording.load(args.file)  # refuses a missing or corrupt file with a clear error
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    cmd = viewer_command(args.file, display=display, web=args.web, port=args.port)
    print(f"{args.file}: {len(runs)} runs ({', '.join(r.label for r in runs)})")
    if cmd[1] == "--web-viewer":
        print(f"serving the web viewer at http://127.0.0.1:{args.port} (Ctrl-C to stop)",
              flush=True)
    return subprocess.call(cmd)


def _add_paper(sub):
    p = sub.add_parser("paper", help="reproduce the paper's figures and numbers",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder")
    p.add_argument("--grid", choices=("full", "reduced"), default="full",
                   help="sweep and stability-map resolution (reduced: a quick smoke run)")
    p.set_defaults(func=_paper)


def _paper(args):
    from adrc_mj import paper

    paper.main(args.out, grid=args.grid, progress=lambda msg: print(msg, file=sys.stderr))
    print(f"wrote {args.out}: figures (PNG), results.json, summary.md")
    return 0


def main(argv=None):
    """Entry point of the ``adrc-mj`` console script."""
    parser = argparse.ArgumentParser(prog="adrc-mj", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_compare(sub)
    _add_replay(sub)
    _add_paper(sub)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:
        print(f"adrc-mj {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
