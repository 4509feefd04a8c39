"""Command line of adrc-mj.

``adrc-mj compare`` runs the main comparison (oADRC and eADRC on a MuJoCo plant under load
steps and sensor noise, over many noise seeds, logged to rerun); ``adrc-mj tune`` prints the
tuning assistant's design for a plant; ``adrc-mj replay FILE.rrd`` opens a recording;
``adrc-mj paper --out DIR`` reproduces the paper's figures and numbers; ``adrc-mj sweep
SPEC.toml --out DIR`` runs a study on the batch engine; ``adrc-mj robustness --out DIR`` the
robustness study (b0 mismatch, plant uncertainty, sensor quality); ``adrc-mj export`` writes
a controller as C99 source.

One ``_add_X(sub)`` / ``_X(args)`` pair per command; nothing heavy is imported before a
command runs (``adrc-mj --help`` stays quick).

Every command checks its arguments and output paths before it computes anything, and writes
nothing when it refuses. Outputs appear whole or not at all (:mod:`adrc_mj.atomic`). A
failure is one line on stderr: exit status 2 for a refused argument or path, 1 for a
diverged simulation, 130 for Ctrl-C; a partial recording kept is named in that line.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import subprocess
import sys
import urllib.parse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from adrc_mj import export_cli
from adrc_mj.errors import DivergenceError
from adrc_mj.robustness import cli as robustness_cli
from adrc_mj.sweep import cli as sweep_cli
from adrc_mj.registry import DESIGN_TARGETS, MODELS
from adrc_mj.validation import integer

if TYPE_CHECKING:
    from adrc_mj.compare import ResolvedCompare

#: compare's default structures (:class:`adrc_mj.compare.CompareConfig`).
STRUCTURES = ("oADRC-A", "oADRC-B", "eADRC")

def _add_compare(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "compare", help="compare oADRC and eADRC structures on one plant and scenario",
        description="Run ADRC structures on the identical scenario over --seeds noise seeds "
        "(and each on its noise-free twin), print the metrics table (mean and 95 %% "
        "confidence interval of the mean over the seeds), write it as JSON and CSV (with the "
        "2.5-97.5 percentiles), log seed 0 of every structure and the min/max envelope of the "
        "other seeds to one rerun recording and draw a PNG. Defaults (None below) depend on "
        "the plant: for the MuJoCo plants a 1 rad step at 0 s and back at 10 s (filter "
        "1/(0.3 s+1)^n), a load step of 0.05 N m (DC motor 0.2 N m) at 5 s removed at 15 s, "
        "encoder noise std 2e-4 rad and 4096-count quantization from 0 s, 20 s, and the "
        "tuning assistant's design (order, omega_cl, k_eso, b0; see adrc-mj tune) for phase "
        "margin >= 45 deg, gain margin >= 6 dB and u noise std <= 0.1 V; for GP1-GP3 the "
        "paper's Fig. 8 setting and tunings (omega_cl = 3 rad/s, k_eso = 8; GP3 2.5 rad/s "
        "and 5).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--plant", default="two_mass", choices=tuple(MODELS),
                   help="plant: MuJoCo models or the paper's LTI plants")
    p.add_argument("--output", default=None,
                   help="controlled output: load_angle, motor_angle (two-mass), angle, speed "
                   "(DC motor); rad or rad/s")
    p.add_argument("--structures", nargs="+", default=list(STRUCTURES),
                   help="case labels: oADRC-A, oADRC-A1 ..., oADRC-B, eADRC; PID adds the "
                   "PID baseline (MuJoCo plants)")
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
    p.add_argument("--c-controller", action="append", default=[], metavar="DIR",
                   help="a folder of C sources with the exporter's ABI (adrc-mj export's "
                   "files or hand-written), built with cc and run in the loop next to the "
                   "structures; repeatable")
    p.add_argument("--c-delay", action="store_true",
                   help="apply the C controllers' u one sample late, as on a board")
    p.add_argument("--allow-unstable", action="store_true",
                   help="simulate even if the loop is unstable on the plant's linear model")
    p.add_argument("--rrd", type=Path, default=Path("runs/compare.rrd"),
                   help="rerun recording to write (via NAME.<pid>.partial.rrd, kept if the "
                   "run fails)")
    p.add_argument("--png", type=Path, default=Path("runs/compare.png"), help="figure (.png)")
    p.add_argument("--json", type=Path, default=Path("runs/compare.json"),
                   help="metrics with configuration (JSON)")
    p.add_argument("--csv", type=Path, default=Path("runs/compare.csv"), help="metrics (CSV)")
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


def _compare_config(args: argparse.Namespace) -> ResolvedCompare:
    import dataclasses

    from adrc_mj.compare import CompareConfig, resolve
    from adrc_mj.design import case_label

    step_times, step_levels = _pairs(args.steps, "--steps")
    load_times, loads = _pairs(args.loads, "--loads")
    resolution = args.resolution
    if args.encoder_counts is not None:
        resolution = 2 * math.pi / integer("--encoder-counts", args.encoder_counts, 1)
    config = CompareConfig(
        plant=args.plant, output=args.output, structures=tuple(args.structures),
        order=args.order, omega_cl=args.omega_cl, k_eso=args.k_eso, b0=args.b0, ts=args.ts,
        duration=args.duration, step_times=step_times, step_levels=step_levels,
        step_tau=args.step_tau, load_times=load_times, loads=loads, noise_std=args.noise_std,
        noise_start=args.noise_start, resolution=resolution, seed=args.seed,
        seeds=args.seeds, rate_limit=args.rate_limit, form=args.form,
        c_controllers=tuple(map(str, args.c_controller)), c_delay=args.c_delay)
    resolved = resolve(config)
    if args.ref_derivatives is None:
        return resolved
    # the oADRC cases by their number of reference derivatives, at the config's order
    others = tuple(s for s in config.structures if not s.startswith("oADRC"))
    cases = tuple(case_label("output", resolved.order, m) for m in args.ref_derivatives)
    return resolve(dataclasses.replace(config, structures=cases + others))


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse bad output paths before anything is simulated, writing nothing that stays."""
    from adrc_mj import atomic, recording

    outputs = {"--rrd": args.rrd, "--png": args.png, "--json": args.json, "--csv": args.csv}
    if args.png.suffix.lower() != ".png":
        raise ValueError(f"--png must name a .png file, got {str(args.png)!r}")
    seen: dict[str, str] = {}
    for option, path in outputs.items():
        other = seen.setdefault(os.path.abspath(path), option)
        if other != option:
            raise ValueError(f"{other} and {option} name the same file {str(path)!r}: give "
                             "each output its own")
    recording.check_writable(args.rrd)
    for option in ("--png", "--json", "--csv"):
        atomic.check_writable(outputs[option], option)


def _compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm  # type: ignore[import-untyped]

    from adrc_mj import compare

    _check_outputs(args)
    config = _compare_config(args)
    # the recorder creates its file with the first run: a refused (unstable) start writes none
    with compare.recorder_for(config, args.rrd) as recorder, \
            tqdm(total=len(config.labels) * (config.seeds + 1), unit="run",
                 bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total} runs "
                 "[{elapsed}<{remaining}]", disable=None, file=sys.stderr) as bar:

        def progress(label: str, runs: float) -> None:
            bar.set_description(f"{label} ({config.seeds} seeds + twin)", refresh=False)
            bar.update(runs)

        result = compare.run(config, recorder=recorder, progress=progress,
                             allow_unstable=args.allow_unstable)
        # inside: if an output fails, the recording is kept as partial, not committed
        compare.plot(result, args.png)
        compare.write_outputs(result, json_path=args.json, csv_path=args.csv)
    print(f"plant {config.plant} ({config.output}), order {config.order}, "
          f"omega_cl = {config.omega_cl:.4g} rad/s, k_eso = {config.k_eso:.4g}, "
          f"b0 = {config.b0:.4g}, ts = {config.ts} s, seeds {config.seed}.."
          f"{config.seed + config.seeds - 1}")
    if config.report is not None:
        print(f"tuning: the tuning assistant's design for {_targets_text(config.report)} "
              f"(limited by {config.report.binding_constraint})")
    if result.margins is not None:
        m = result.margins
        print(f"linear-model loop: gain margin {m['gain_margin']:.3g}, phase margin "
              f"{m['phase_margin_deg']:.3g} deg, {'stable' if m['stable'] else 'UNSTABLE'}")
    print(f"metrics over {config.seeds} seeds: mean ± half-width of the 95 % confidence "
          "interval of the mean (percentiles in the JSON and CSV)")
    print(compare.format_table(result.metrics))
    print(f"\nrecording: {args.rrd}  (open it: adrc-mj replay {args.rrd})")
    print(f"figure:    {args.png}\nmetrics:   {args.json}, {args.csv}")
    return 0


def _targets_text(report: Any) -> str:
    t = report.targets
    parts = [f"phase margin >= {t['phase_margin_deg']:g} deg",
             f"gain margin >= {t['gain_margin_db']:g} dB"]
    if t.get("delay_margin") is not None:
        parts.append(f"delay margin >= {t['delay_margin']:g} s")
    if t.get("u_noise_std") is not None:
        parts.append(f"u noise std <= {t['u_noise_std']:g}")
    return ", ".join(parts)


def _add_tune(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "tune", help="the tuning assistant: the highest-bandwidth ADRC tuning meeting targets",
        description="Search the ADRC tuning (order, omega_cl, k_eso in [2, 10], b0 = "
        "|(j w_o)^n G(j w_o)| at the ESO bandwidth w_o) with the largest omega_cl whose loop "
        "on the plant's linear model (ZOH, dead time) meets the phase, gain and delay margin "
        "targets and the budget on the std of u caused by the encoder's noise and "
        "quantisation; print it with its margins and the binding constraint. The tuning "
        "serves every structure (oADRC-A ... oADRC-B, eADRC share G_FB).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--plant", default="two_mass", choices=tuple(MODELS), help="plant model")
    p.add_argument("--output", default=None, help="controlled output (default: the model's)")
    p.add_argument("--order", type=int, default=None,
                   help="ADRC order 1-4 (default: try each, keep the fastest)")
    p.add_argument("--pm", type=float, default=DESIGN_TARGETS["phase_margin_deg"],
                   help="smallest phase margin (deg)")
    p.add_argument("--gm-db", type=float, default=DESIGN_TARGETS["gain_margin_db"],
                   help="smallest gain margin (dB)")
    p.add_argument("--delay-margin", type=float, default=None,
                   help="smallest delay margin (s); default none")
    p.add_argument("--u-noise", type=float, default=None,
                   help="largest std of u caused by the sensor noise and quantisation (V); "
                   "default none")
    p.add_argument("--noise-std", type=float, default=None,
                   help="sensor noise std (output unit); default the model's scenario's")
    p.add_argument("--resolution", type=float, default=None,
                   help="sensor quantization step (output unit); default the model's")
    p.add_argument("--ts", type=float, default=1e-3, help="control period (s)")
    p.set_defaults(func=_tune)


def _tune(args: argparse.Namespace) -> int:
    from adrc_mj import assistant
    from adrc_mj.signals import SensorModel

    spec = MODELS[args.plant]
    plant = spec.make_plant(args.output, args.ts)
    s = spec.scenario
    sensor = SensorModel(noise_std=s.noise_std if args.noise_std is None else args.noise_std,
                         resolution=s.resolution if args.resolution is None
                         else args.resolution)
    report = assistant.tune(plant, args.order, phase_margin_deg=args.pm,
                            gain_margin_db=args.gm_db, delay_margin=args.delay_margin,
                            u_noise_std=args.u_noise, sensor=sensor)
    print(f"plant {spec.name} ({plant.output if hasattr(plant, 'output') else 'y'}), targets: "
          f"{_targets_text(report)}")
    print(report.format())
    return 0


#: The only address the viewer's servers listen on.
HOST = "127.0.0.1"


def _add_replay(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="open a recording in the rerun viewer",
                       description="Check FILE.rrd (a truncated or incomplete recording is "
                       "refused unless --partial), then open it in the native rerun viewer "
                       "where a display exists; otherwise serve the web viewer and its data "
                       f"on {HOST} only and print the address that opens the recording.")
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


def free_port(host: str = HOST) -> int:
    """A TCP port free on ``host`` now (the kernel's choice for port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def check_port(port: Any, option: str, what: str, host: str = HOST) -> int:
    """``port`` as int if it can be listened on at ``host``, else an error saying which
    port is taken and how to choose another.

    Raises
    ------
    ValueError
        If ``port`` is not an integer in 1..65535.
    OSError
        If it is in use (or may not be bound).
    """
    port = integer(option, port, 1, 65535)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the viewer binds
        try:
            sock.bind((host, port))
        except OSError as err:
            raise OSError(f"port {port} ({option}, {what}) is not free on {host} "
                          f"({err.strerror or err}): pick another with {option} N, or leave "
                          f"{option} out to use a free port") from err
    return port


def viewer_ports(web_port: int | None = None, grpc_port: int | None = None,
                 host: str = HOST) -> tuple[int, int]:
    """The (web viewer, gRPC) ports: each the one given (checked free) or a free one."""
    web = (free_port(host) if web_port is None
           else check_port(web_port, "--port", "the web viewer", host))
    grpc = None
    while grpc is None or grpc == web:
        grpc = (free_port(host) if grpc_port is None
                else check_port(grpc_port, "--grpc-port", "rerun's data server", host))
        if grpc == web and grpc_port is not None:
            raise ValueError(f"--port and --grpc-port must differ, got {web} for both")
    return web, grpc


def viewer_url(web_port: int, grpc_port: int, host: str = HOST) -> str:
    """Address that opens the served recording in the web viewer: the viewer page with the
    data server's proxy URL ``rerun+http://HOST:G/proxy`` URL-encoded in its ``url``
    parameter (the bare page opens rerun's welcome screen)."""
    data = urllib.parse.quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_port}/?url={data}"


def rerun_executable() -> str:
    """The rerun viewer binary (not the ``rerun`` Python wrapper, whose pid is not the
    viewer's), else whatever ``rerun`` is on the PATH."""
    try:
        import rerun_cli  # type: ignore[import-untyped]
    except ImportError:
        rerun_cli = None
    if rerun_cli is not None:
        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file():
            return str(binary)
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def viewer_command(path: str | os.PathLike[str], *, display: bool, web: bool = False,
                   web_port: int, grpc_port: int, host: str = HOST) -> list[str]:
    """The rerun command that shows ``path``: native with a display, else the web viewer;
    every server bound to ``host`` (rerun binds 0.0.0.0 unless told ``--bind``)."""
    cmd = [rerun_executable(), "--bind", host, "--port", str(grpc_port)]
    if not display or web:
        cmd += ["--web-viewer", "--web-viewer-port", str(web_port)]
    return [*cmd, str(path)]


def _replay(args: argparse.Namespace) -> int:
    from adrc_mj import recording

    # refuses a missing, corrupt or (unless --partial) incomplete file before any viewer
    runs = recording.load(args.file, allow_partial=args.partial)
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    web = args.web or not display
    web_port, grpc_port = viewer_ports(args.port if web else None, args.grpc_port)
    cmd = viewer_command(args.file, display=display, web=args.web, web_port=web_port,
                         grpc_port=grpc_port)
    print(f"{args.file}: {len(runs)} runs ({', '.join(r.label for r in runs)})")
    if web:
        print(f"open {viewer_url(web_port, grpc_port)} (Ctrl-C to stop)", flush=True)
    return subprocess.call(cmd)


def _add_paper(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's figures and numbers",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder")
    p.add_argument("--grid", choices=("full", "reduced"), default="full",
                   help="sweep and stability-map resolution (reduced: a quick smoke run)")
    p.set_defaults(func=_paper)


def _paper(args: argparse.Namespace) -> int:
    from adrc_mj import paper

    paper.main(args.out, grid=args.grid, progress=lambda msg: print(msg, file=sys.stderr))
    print(f"wrote {args.out}: figures (PNG), results.json, summary.md")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``adrc-mj`` console script."""
    parser = argparse.ArgumentParser(prog="adrc-mj", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_compare(sub)
    _add_tune(sub)
    _add_replay(sub)
    _add_paper(sub)
    sweep_cli.add_parser(sub)
    robustness_cli.add_parser(sub)
    export_cli.add_parser(sub)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt as err:
        return _fail(args, "interrupted (Ctrl-C)", err, 130)
    except DivergenceError as err:
        at = "" if err.t is None else f" at t = {err.t:.6g} s"
        return _fail(args, f"error: the simulation diverged{at}: {err}", err, 1)
    except (ValueError, OSError) as err:
        return _fail(args, f"error: {err}", err, 2)


def _fail(args: argparse.Namespace, message: str, err: BaseException, status: int) -> int:
    """Report a failure in one line on stderr (with the exception's notes, e.g. the partial
    recording kept) and return the exit status."""
    line = "; ".join([message, *getattr(err, "__notes__", ())])
    print(f"adrc-mj {args.command}: {line}".replace("\n", " "), file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
