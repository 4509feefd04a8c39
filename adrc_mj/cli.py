"""Command line of adrc-mj.

One ``_add_X(sub)`` / ``_X(args)`` pair per command; nothing heavy is imported before a
command runs (``adrc-mj --help`` stays quick). Every command checks its arguments and output
paths before it computes anything and writes nothing when it refuses; outputs appear whole
or not at all (:mod:`adrc_mj.core.atomic`). A failure is one line on stderr: exit status 2 for a
refused argument or path, 1 for a diverged simulation or a dead worker process, 130 for
Ctrl-C, 143 for SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from adrc_mj import export_cli
from adrc_mj.studies import scenario_text
from adrc_mj.io.cliformat import HelpFormatter, VersionAction, add_quiet, as_typed
from adrc_mj.identification import cli as identify_cli
from adrc_mj.io.children import run_in_group as run_viewer
from adrc_mj.core.errors import DivergenceError, Terminated, WorkerError
from adrc_mj.studies.robustness import cli as robustness_cli
from adrc_mj.studies.sweep import cli as sweep_cli
from adrc_mj.studies.registry import DESIGN_TARGETS, MODELS
from adrc_mj.simulation.tables import TRACE_FORMATS
from adrc_mj.studies.user_model import add_model_options, chirp_line, model_options
from adrc_mj.linear.search import U_NOISE_ACTUATOR_FRACTION
from adrc_mj.core.validation import integer
from adrc_mj.io.viewer import (HOST, check_port, free_port, rerun_executable,  # noqa: F401
                            viewer_command, viewer_ports, viewer_url)

if TYPE_CHECKING:
    from adrc_mj.studies.compare import ResolvedCompare
    from adrc_mj.plants.mujoco_plant import MujocoPlant

#: compare's default structures (:class:`adrc_mj.studies.compare.CompareConfig`).
STRUCTURES = ("oADRC-A", "oADRC-B", "eADRC")

#: What ``adrc-mj --help`` says (the module docstring is for developers).
DESCRIPTION = """\
A MuJoCo-backed test-bed for linear ADRC in output and error form (Madonski, Herbst,
Stankovic, Control Theory and Technology 2023).

conventions: --out DIR is the folder of a command's outputs (compare, paper, sweep,
robustness, export, identify); --quiet drops the progress report (compare, paper, sweep,
robustness), which is also off when stderr is not a terminal. A refused argument or path
writes nothing and exits with status 2, a diverged simulation 1, Ctrl-C 130, each with one
line on stderr.
"""

#: compare's output files inside --out, by option.
COMPARE_FILES = {"--rrd": "compare.rrd", "--png": "compare.png", "--json": "compare.json",
                 "--csv": "compare.csv"}

def _add_compare(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "compare", help="compare oADRC and eADRC structures on one plant and scenario",
        description="Run ADRC structures on the identical scenario over --seeds noise seeds "
        "(and each on its noise-free twin), print the metrics table (mean and 95 % "
        "confidence interval of the mean over the seeds), write it as JSON and CSV (with the "
        "2.5-97.5 percentiles), log seed 0 of every structure and the min/max envelope of the "
        "other seeds to one rerun recording and draw a PNG. The defaults not shown below "
        "depend on the plant: for the MuJoCo plants a 1 rad step at 0 s and back at 10 s (filter "
        "1/(0.3 s+1)^n), a load step of 0.05 N m (DC motor 0.2 N m) at 5 s removed at 15 s, "
        "encoder noise std 2e-4 rad and 4096-count quantization from 0 s, 20 s, and the "
        "tuning assistant's design (order, omega_cl, k_eso, b0; see adrc-mj tune) for phase "
        "margin >= 45 deg, gain margin >= 6 dB and u noise std <= 0.1 V; for GP1-GP3 the "
        "paper's Fig. 8 setting and tunings (omega_cl = 3 rad/s, k_eso = 8; GP3 2.5 rad/s "
        "and 5). The design, its margins and the scenario are printed before the runs.",
        formatter_class=HelpFormatter)
    p.add_argument("--plant", default="two_mass", choices=tuple(MODELS),
                   help="plant: MuJoCo models or the paper's LTI plants")
    p.add_argument("--output", default=None,
                   help="controlled output: load_angle, motor_angle (two-mass), angle, speed "
                   "(DC motor); rad or rad/s")
    p.add_argument("--structures", nargs="+", default=list(STRUCTURES), metavar="LABEL",
                   help="case labels: oADRC-A, oADRC-A1 ..., oADRC-B, eADRC; PID adds the "
                   f"PID baseline (MuJoCo plants); default: {' '.join(STRUCTURES)}")
    p.add_argument("--ref-derivatives", type=int, nargs="+", default=None, metavar="M",
                   help="run oADRC with M reference derivatives (0 = case A, order = case B) "
                   "instead of the oADRC labels in --structures")
    p.add_argument("--order", type=int, default=None,
                   help="ADRC order n (MuJoCo: the tuning assistant's choice among 1-4 by "
                   "default; given, the assistant tunes that order)")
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
    p.add_argument("--loads", action="append", default=None, metavar="FORM",
                   help="the load d (N m on the load joint of MuJoCo plants, units of u at the "
                   "input of LTI plants; the unit 'd' below), repeatable: the forms given add "
                   "up and replace the plant's own load steps ('' for no load); lists as a/b/c. "
                   f"Forms: {scenario_text.loads_help()}. Random forms draw from the run's "
                   "seed. Example: --loads 5:0.05,15:-0.05 --loads ou:std=0.02,tau=0.2")
    p.add_argument("--scenario", default=None, metavar="FILE.toml",
                   help="the scenario from a TOML file (every part optional, each replacing "
                   "the plant's default; the options above and below override it): duration "
                   "(s); [reference] steps = [[t, level], ..] (s, output unit), tau (s); "
                   "[loads] steps = [[t, increment], ..] (s, d) and a table per load model "
                   "([loads.ou] std = .., tau = .., with the keys of --loads); [sensor] "
                   "noise_std, noise_start, resolution, [sensor.outliers], [sensor.dropouts] "
                   "(keys of --sensor); [[plant_change]] parameter, value, time, relative")
    p.add_argument("--sensor", action="append", default=None, metavar="FAULT",
                   help="sensor faults, repeatable: outliers:rate=R,std=S single-sample spikes "
                   "N(0, S^2) (output unit) at Poisson rate R (1/s); dropouts:rate=R,length=L "
                   "the sensor holds its last value for L (s), starting at rate R (1/s)")
    p.add_argument("--plant-change", action="append", default=None, metavar="NAME=VALUE@T",
                   help="change a plant parameter at time T (s) for the rest of the run, "
                   "repeatable (MuJoCo plants): load_inertia (kg m^2), friction (N m, "
                   "Coulomb, motor joint), motor_damping (N m s/rad); VALUE absolute or "
                   "xFACTOR times the model's value, e.g. load_inertia=x2@2.5")
    p.add_argument("--noise-std", type=float, default=None,
                   help="std of the Gaussian sensor noise (output unit)")
    p.add_argument("--noise-start", type=float, default=None, help="noise starts here (s)")
    p.add_argument("--resolution", type=float, default=None,
                   help="sensor quantization step (output unit), 0 = off")
    p.add_argument("--encoder-counts", type=int, default=None,
                   help="quantization as encoder counts per revolution (overrides "
                   "--resolution)")
    p.add_argument("--seed", type=int, default=0, help="first seed of the sensor noise")
    p.add_argument("--seeds", type=int, default=16,
                   help="number N of noise seeds (seed .. seed + N - 1) per structure")
    p.add_argument("--rate-limit", type=float, default=None, metavar="V_PER_S",
                   help="largest rate of change of every ADRC's u (units of u per second, V/s "
                   "on the MuJoCo plants); default: no limit (PID: not applied)")
    p.add_argument("--form", choices=("positional", "incremental"), default=None,
                   help="realisation of every ADRC's state-space law: u from the ESO state "
                   "(positional) or u[k] = u[k-1] + du[k] (incremental, windup-free under "
                   "limits); default: positional")
    add_model_options(p)
    p.add_argument("--controller", action="append", default=[], metavar="MODULE:FACTORY[:LABEL]",
                   help="a user's controller: factory(info) gets the plant's ts, limits and "
                   "linear model and returns a Controller (step, reset, ts) or a policy (act); "
                   "run like a structure; repeatable (see adrc_mj.agents.custom)")
    p.add_argument("--c-controller", action="append", default=[], metavar="DIR",
                   help="a folder of C sources with the exporter's ABI (adrc-mj export's "
                   "files or hand-written), built with cc and run in the loop next to the "
                   "structures; repeatable")
    p.add_argument("--c-delay", action="store_true",
                   help="apply the C controllers' u one sample late, as on a board")
    p.add_argument("--allow-unstable", action="store_true",
                   help="simulate even if the loop is unstable on the plant's linear model")
    p.add_argument("--out", type=Path, default=Path("runs"), metavar="DIR",
                   help="folder of the four outputs compare.rrd, compare.png, compare.json, "
                   "compare.csv (created when the run starts)")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="rerun recording, instead of DIR/compare.rrd (written via "
                   "NAME.<pid>.partial.rrd, kept if the run fails)")
    p.add_argument("--png", type=Path, default=None, metavar="FILE",
                   help="figure (.png), instead of DIR/compare.png")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="metrics with configuration (JSON), instead of DIR/compare.json")
    p.add_argument("--csv", type=Path, default=None, metavar="FILE",
                   help="metrics (CSV), instead of DIR/compare.csv")
    p.add_argument("--traces", type=Path, default=None, metavar="FILE",
                   help="also write the signals of seed 0 and of the noise-free twin of "
                   "every structure as a tidy table, by suffix: .parquet (units in the field "
                   "metadata), .csv or .mat (MATLAB, scipy.io.savemat); default: none")
    add_quiet(p)
    p.set_defaults(func=_compare)


def _pairs(text: str | None, name: str) -> tuple[tuple[float, ...] | None,
                                               tuple[float, ...] | None]:
    if text is None:
        return None, None
    try:
        pairs = [item.split(":") for item in text.split(",") if item.strip()]
        times, values = zip(*((float(a), float(b)) for a, b in pairs)) if pairs else ((), ())
    except ValueError:
        raise ValueError(f"{name} must be time:value pairs separated by commas, got {text!r}")
    return tuple(times), tuple(values)


def _scenario_options(args: argparse.Namespace) -> dict[str, Any]:
    """compare's scenario fields of :class:`adrc_mj.studies.compare.CompareConfig`: those of
    ``--scenario FILE``, overridden by every scenario option given (None: the model's)."""
    from adrc_mj.studies.registry import MODELS

    outputs = getattr(MODELS.get(args.plant), "outputs", ())
    angle = next((o for o in ("load_angle", "angle") if o in outputs), "angle")
    values = ({} if args.scenario is None else
              scenario_text.scenario_file(args.scenario, angle_output=angle))
    step_times, step_levels = _pairs(args.steps, "--steps")
    load_times, loads, models = (None, None, None) if args.loads is None else \
        scenario_text.loads_of(args.loads, "--loads", angle_output=angle)
    resolution = args.resolution
    if args.encoder_counts is not None:
        resolution = 2 * math.pi / integer("--encoder-counts", args.encoder_counts, 1)
    given = dict(duration=args.duration, step_times=step_times, step_levels=step_levels,
                 step_tau=args.step_tau, load_times=load_times, loads=loads,
                 disturbances=models, noise_std=args.noise_std, noise_start=args.noise_start,
                 resolution=resolution, **scenario_text.sensor_faults(args.sensor or []),
                 changes=tuple(scenario_text.plant_change(text)
                               for text in args.plant_change or ())
                 or None)
    return values | {key: value for key, value in given.items() if value is not None}


def _as_typed(err: ValueError, args: argparse.Namespace) -> ValueError:
    """``err`` with the run length named as its option and the way out where the tuning rule
    found no tuning (:func:`main` names the leading parameter as typed)."""
    name = str(err).partition(" ")[0]
    text = str(err).replace("duration = ", "--duration = ")
    if name == "label" and args.ref_derivatives is not None:
        text += " (from --ref-derivatives: M is 0 .. the order)"
    if name == "no":  # the tuning assistant: "no tuning of ... meets the targets"
        text += ("; give a full tuning (--omega-cl, --k-eso and --b0, with --order) to run "
                 "one anyway" + ("" if args.order is None else ", or leave --order out"))
    return ValueError(text)


def _compare_config(args: argparse.Namespace) -> ResolvedCompare:
    """The resolved configuration of compare's arguments; a refusal names the option."""
    try:
        return _resolve_compare(args)
    except ValueError as err:
        raise _as_typed(err, args) from err


def _resolve_compare(args: argparse.Namespace) -> ResolvedCompare:
    import dataclasses

    from adrc_mj.studies.compare import CompareConfig, resolve
    from adrc_mj.kernel.design import case_label

    config = CompareConfig(
        plant=args.plant, output=args.output, structures=tuple(args.structures),
        order=args.order, omega_cl=args.omega_cl, k_eso=args.k_eso, b0=args.b0, ts=args.ts,
        **_scenario_options(args), seed=args.seed,
        seeds=args.seeds, rate_limit=args.rate_limit, form=args.form,
        c_controllers=tuple(map(str, args.c_controller)), c_delay=args.c_delay,
        controllers=tuple(args.controller),
        **model_options(args))
    resolved = resolve(config)
    if args.ref_derivatives is None:
        return resolved
    # the oADRC cases by their number of reference derivatives, at the config's order
    others = tuple(s for s in config.structures if not s.startswith("oADRC"))
    cases = tuple(case_label("output", resolved.order, m) for m in args.ref_derivatives)
    return resolve(dataclasses.replace(config, structures=cases + others))


def compare_paths(args: argparse.Namespace) -> dict[str, Path]:
    """compare's output file per option: the option's path if given, else the file's name
    inside ``--out``."""
    paths = {option: getattr(args, option[2:]) or args.out / name
             for option, name in COMPARE_FILES.items()}
    return paths | ({} if args.traces is None else {"--traces": args.traces})


def _check_outputs(paths: dict[str, Path]) -> None:
    """Refuse bad output paths before anything is simulated, writing nothing that stays."""
    from adrc_mj.core import atomic
    from adrc_mj.io import recording

    if paths["--png"].suffix.lower() != ".png":
        raise ValueError(f"--png must name a .png file, got {str(paths['--png'])!r}")
    seen: dict[str, str] = {}
    for option, path in paths.items():
        other = seen.setdefault(os.path.abspath(path), option)
        if other != option:
            raise ValueError(f"{other} and {option} name the same file {str(path)!r}: give "
                             "each output its own")
    recording.check_writable(paths["--rrd"])
    for option in paths.keys() - {"--rrd"}:
        atomic.check_writable(paths[option], option)
    if "--traces" in paths and paths["--traces"].suffix.lower() not in TRACE_FORMATS:
        raise ValueError(f"--traces must name a {', '.join(TRACE_FORMATS)} file, got "
                         f"{str(paths['--traces'])!r}")


def _print_setting(config: ResolvedCompare) -> None:
    """The design, the tuning's source and the scenario, before anything runs."""
    from adrc_mj.studies.report import setting_rows

    print(f"plant {config.plant} ({config.output}), order {config.order}, "
          f"omega_cl = {config.omega_cl:.4g} rad/s, k_eso = {config.k_eso:.4g}, "
          f"b0 = {config.b0:.4g}, ts = {config.ts} s, seeds {config.seed}.."
          f"{config.seed + config.seeds - 1}")
    if config.report is not None:
        print(f"tuning: the tuning assistant's design for {config.report.describe_targets()} "
              f"(limited by {config.report.binding_constraint})")
    for key, value in setting_rows(config):
        if key in ("reference", "load", "sensor", "changes", "duration"):
            print(f"{key + ':':11s}{value}")
    if getattr(config.model, "layout", None) == "rig":  # a user's MJCF: its FD model checked
        print(chirp_line(cast("MujocoPlant", config.make_plant())))


def _check_margins(config: ResolvedCompare, allow_unstable: bool) -> None:
    """Print the linear-model loop's margins; refuse an unstable loop unless allowed."""
    m = config.margins()
    if m is None:
        return
    print(f"linear-model loop: gain margin {m['gain_margin']:.3g}, phase margin "
          f"{m['phase_margin_deg']:.3g} deg, {'stable' if m['stable'] else 'UNSTABLE'}",
          flush=True)
    if not m["stable"] and not allow_unstable:
        raise ValueError(
            f"the closed loop is unstable on the plant's linear model (gain margin "
            f"{m['gain_margin']:.3g}, phase margin {m['phase_margin_deg']:.3g} deg at "
            f"omega_cl = {config.omega_cl:g} rad/s, k_eso = {config.k_eso:g}): lower "
            "--omega-cl or --k-eso, or give --allow-unstable to simulate it anyway")


def _progress_bar(config: ResolvedCompare, quiet: bool) -> Any:
    """compare's progress bar on stderr: none with ``quiet`` or when stderr is no terminal."""
    from tqdm import tqdm  # type: ignore[import-untyped]

    return tqdm(total=len(config.labels) * (config.seeds + 1), unit="run",
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total} runs "
                "[{elapsed}<{remaining}]",  # the first batch's structures first
                desc=_bar_label(config, ", ".join(config.batch_groups()[0])),
                disable=True if quiet else None, file=sys.stderr)


def _bar_label(config: ResolvedCompare, label: str) -> str:
    return f"{label} ({config.seeds} seeds + twin)"


def _compare(args: argparse.Namespace) -> int:
    from adrc_mj.studies import compare

    paths = compare_paths(args)
    _check_outputs(paths)
    if not args.quiet and None in (args.order, args.omega_cl, args.k_eso, args.b0) \
            and MODELS[args.plant].is_mujoco:  # the assistant takes seconds: say so first
        print(f"{args.plant}: the tuning assistant searches the design ...", flush=True)
    config = _compare_config(args)
    _print_setting(config)
    # the recorder creates its file with the first run: a refused (unstable) start writes
    # none; made before the margins line, so the simulation starts right after that line
    recorder = compare.recorder_for(config, paths["--rrd"])
    _check_margins(config, args.allow_unstable)
    with recorder, _progress_bar(config, args.quiet) as bar:

        def progress(label: str, runs: float) -> None:
            bar.set_description_str(_bar_label(config, label), refresh=False)
            bar.update(min(runs, bar.total - bar.n))  # fractions: never past the total

        result = compare.run(config, recorder=recorder, progress=progress,
                             allow_unstable=True)  # checked above
        # inside: if an output fails, the recording is kept as partial, not committed
        compare.plot(result, paths["--png"])
        compare.write_outputs(result, json_path=paths["--json"], csv_path=paths["--csv"])
        if "--traces" in paths:
            _write_traces(result, paths["--traces"])
    print("metrics of 1 seed (no interval: --seeds 2 or more for one)" if config.seeds == 1
          else f"metrics over {config.seeds} seeds: mean +/- the distances to the ends of the "
          "95 % BCa bootstrap interval of the mean (scipy.stats.bootstrap, 9999 resamples; "
          "percentiles in the JSON and CSV)")
    print(compare.format_table(result.metrics, units=compare.units(config)))
    for label, why in result.failed.items():
        print(f"FAILED {label}: {why}")
    print(f"\nrecording: {paths['--rrd']}  (open it: adrc-mj replay {paths['--rrd']})")
    print(f"figure:    {paths['--png']}\nmetrics:   {paths['--json']}, {paths['--csv']}")
    if "--traces" in paths:
        print(f"traces:    {paths['--traces']}")
    return 0


def _write_traces(result: Any, path: Path) -> None:
    """Seed 0 and the noise-free twin of every run of a comparison as one tidy table."""
    from adrc_mj.simulation.tables import batch_frame, write_traces

    labels = list(result.trajectories)
    runs = [result.trajectories[k] for k in labels] + [result.twins[k] for k in labels]
    kind = [f"seed {result.config.seed}"] * len(labels) + ["noise-free twin"] * len(labels)
    write_traces(batch_frame(runs, {"run": kind}), path)


def _optional(text: str) -> float | None:
    """A float, or None for ``none``."""
    return None if text.strip().lower() == "none" else float(text)


def _add_tune(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "tune", help="the tuning assistant: the highest-bandwidth ADRC tuning meeting targets",
        description="Search the ADRC tuning (order 1-4, k_eso in [2, 10], omega_cl over four "
        "decades up to k_eso omega_cl ts = 2, b0 = sign(K) |(j w_o)^n G(j w_o)| at the ESO "
        "bandwidth w_o) with the largest omega_cl whose loop on the plant's linear model (ZOH, "
        "dead time) meets the phase, gain and delay margin targets and the budget on the std "
        "of u caused by the sensor's noise and quantisation (capped at "
        f"{100 * U_NOISE_ACTUATOR_FRACTION:g} % of the actuator's half-range); print it with "
        "its margins, the binding constraint and the feasible islands. The tuning serves "
        "every structure (oADRC-A ... oADRC-B, eADRC share G_FB). The defaults are the "
        "targets shared with compare, the registry and the envs.",
        formatter_class=HelpFormatter)
    p.add_argument("--plant", default="two_mass", choices=tuple(MODELS), help="plant model")
    p.add_argument("--output", default=None,
                   help="controlled output (default: the model's): load_angle, motor_angle "
                   "(two-mass), angle, speed (DC motor); rad or rad/s")
    p.add_argument("--order", type=int, default=None,
                   help="ADRC order 1-4 (default: try each, keep the fastest)")
    p.add_argument("--pm", type=float, default=DESIGN_TARGETS.phase_margin_deg,
                   help="smallest phase margin (deg)")
    p.add_argument("--gm-db", type=float, default=DESIGN_TARGETS.gain_margin_db,
                   help="smallest gain margin (dB)")
    p.add_argument("--delay-margin", type=_optional, default=DESIGN_TARGETS.delay_margin,
                   help="smallest delay margin (s), or none")
    p.add_argument("--u-noise", type=_optional, default=DESIGN_TARGETS.u_noise_std,
                   help="largest std of u caused by the sensor noise and quantisation (units "
                   "of u: V on the rigs), or none (then only the actuator cap applies)")
    p.add_argument("--noise-std", type=float, default=None,
                   help="sensor noise std (output unit); default: the model's scenario's")
    p.add_argument("--resolution", type=float, default=None,
                   help="sensor quantization step (output unit); default: the model's")
    p.add_argument("--ts", type=float, default=1e-3, help="control period (s)")
    add_model_options(p)
    p.set_defaults(func=_tune)


def _tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from adrc_mj.linear import assistant
    from adrc_mj.plants.mujoco_plant import MujocoPlant
    from adrc_mj.simulation.signals import SensorModel
    from adrc_mj.studies.user_model import user_model

    spec = MODELS[args.plant] if args.model is None else user_model(
        args.model, output=args.output or "", actuator=args.actuator,
        load_joint=args.load_joint, allow_unstable=args.allow_unstable_plant, ts=args.ts)
    plant = spec.make_plant(args.output, args.ts)
    s = spec.scenario
    sensor = SensorModel(noise_std=s.noise_std if args.noise_std is None else args.noise_std,
                         resolution=s.resolution if args.resolution is None
                         else args.resolution)
    targets = assistant.Targets(args.pm, args.gm_db, args.delay_margin, args.u_noise)
    with tqdm(total=1, unit="tuning", delay=0.5, disable=None, file=sys.stderr,
              bar_format="searching: {percentage:3.0f}%|{bar}| {n}/{total} tunings "
              "[{elapsed}<{remaining}]") as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        report = assistant.tune(plant, args.order, targets=targets, sensor=sensor,
                                progress=progress)
    print(f"plant {spec.name} ({plant.output if hasattr(plant, 'output') else 'y'}), targets: "
          f"{report.describe_targets()}")
    if isinstance(plant, MujocoPlant) and args.model is not None:
        print(chirp_line(plant))
    if isinstance(plant, MujocoPlant) and plant.delay > 0:
        print(f"dead time {1e3 * plant.delay:g} ms in the loop: the model's actuator delay "
              f"{1e3 * float(plant.model.actuator_delay[plant.indices.actuator]):g} ms, up to whole "
              "control periods")
    print(report.format())
    return 0




def _add_replay(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="open a recording in the rerun viewer",
                       description="Check FILE.rrd (a truncated or incomplete recording is "
                       "refused unless --partial), then open it in the native rerun viewer "
                       "where a display exists; otherwise serve the web viewer and its data "
                       f"on {HOST} only and print the address that opens the recording.",
                       formatter_class=HelpFormatter)
    p.add_argument("file", type=Path, help="recording (.rrd)")
    p.add_argument("--web", action="store_true", help="use the web viewer even with a display")
    p.add_argument("--port", type=int, default=None,
                   help="port of the web viewer (HTTP); default: a free port")
    p.add_argument("--grpc-port", type=int, default=None,
                   help="port of rerun's data (gRPC) server; default: a free port")
    p.add_argument("--partial", action="store_true",
                   help="open an incomplete recording (NAME.<pid>.partial.rrd of a failed "
                   "run, or a truncated file); its complete runs are listed")
    p.set_defaults(func=_replay)


def _replay(args: argparse.Namespace) -> int:
    from adrc_mj.io import recording

    # refuses a missing, corrupt or (unless --partial) incomplete file before any viewer
    runs = recording.load(args.file, allow_partial=args.partial)
    if args.file.suffix != ".rrd":
        raise ValueError(f"the recording must be named *.rrd (the viewer opens files by their "
                         f"extension), got {str(args.file)!r}")
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    web = args.web or not display
    web_port, grpc_port = viewer_ports(args.port if web else None, args.grpc_port)
    cmd = viewer_command(args.file, display=display, web=args.web, web_port=web_port,
                         grpc_port=grpc_port)
    print(f"{args.file}: {len(runs)} runs ({', '.join(r.label for r in runs)})")
    if web:
        print(f"open {viewer_url(web_port, grpc_port)} (Ctrl-C to stop)", flush=True)
    return run_viewer(cmd)


def _add_paper(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "paper", help="reproduce the paper's figures and numbers",
        description="Reproduce the paper's figures (4a/b, 5, 6, 7, 8, 10, 11), a stability "
        "map, continuous-time runs and a literal implementation of the error-form equations "
        "on its LTI plants GP1-GP3, and write into DIR the figures (PNG), results.json "
        "(every number with its configuration) and summary.md (each claim, the measured "
        "evidence, a verdict, the assumed settings). DIR is replaced as a whole, and only if "
        "it is missing, empty or an earlier adrc-mj output.", formatter_class=HelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/paper"), metavar="DIR",
                   help="output folder")
    grid = p.add_mutually_exclusive_group()
    grid.add_argument("--grid", choices=("full", "reduced"), default="full",
                      help="sweep and stability-map resolution (reduced: a quick smoke run)")
    grid.add_argument("--quick", dest="grid", action="store_const", const="reduced",
                      help="the same as --grid reduced (as robustness --quick)")
    add_quiet(p)
    p.set_defaults(func=_paper)


def _paper(args: argparse.Namespace) -> int:
    from adrc_mj.studies import paper

    paper.main(args.out, grid=args.grid,
               progress=None if args.quiet else lambda msg: print(msg, file=sys.stderr))
    print(f"wrote {args.out}: figures (PNG), results.json, summary.md")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``adrc-mj`` parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="adrc-mj", description=DESCRIPTION,
                                     formatter_class=HelpFormatter)
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_compare(sub)
    _add_tune(sub)
    _add_replay(sub)
    _add_paper(sub)
    sweep_cli.add_parser(sub)
    robustness_cli.add_parser(sub)
    export_cli.add_parser(sub)
    identify_cli.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``adrc-mj`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt as err:
        return _fail(args, "interrupted (Ctrl-C)", err, 130)
    except Terminated as err:
        return _fail(args, "terminated (SIGTERM)", err, 143)
    except WorkerError as err:
        return _fail(args, f"error: {err}", err, 1)
    except DivergenceError as err:
        at = "" if err.t is None else f" at t = {err.t:.6g} s"
        return _fail(args, f"error: the simulation diverged{at}: {err}", err, 1)
    except ValueError as err:  # named as the option typed
        [sub] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        return _fail(args, f"error: {as_typed(str(err), sub.choices[args.command])}", err, 2)
    except OSError as err:
        return _fail(args, f"error: {err}", err, 2)


def _fail(args: argparse.Namespace, message: str, err: BaseException, status: int) -> int:
    """Report a failure in one line on stderr (with the exception's notes, e.g. the partial
    recording kept) and return the exit status."""
    line = "; ".join([message, *getattr(err, "__notes__", ())])
    print(f"adrc-mj {args.command}: {line}".replace("\n", " "), file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
