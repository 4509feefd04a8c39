"""Equal numbers before and after a refactoring: generate the project's outputs, compare two sets.

Usage::

    python scripts/check_equal_numbers.py generate OUT [--source TREE] [--full]
    python scripts/check_equal_numbers.py compare BASELINE NEW

``generate`` runs, with this interpreter and the adrc_mj package of ``TREE`` (default: this
checkout; put first on ``PYTHONPATH``), into the folder OUT:

- ``compare/``: ``adrc-mj compare`` JSON and CSV of three settings: the default plant and
  design with ``--seeds 4`` and the PID baseline added; GP2 with ``--seeds 2``; GP2 in the
  incremental form under a rate limit of 50 units/s (``--seeds 2``); with ``--full`` also
  the default command (16 seeds);
- ``paper/results.json`` of ``adrc-mj paper`` (full grid);
- ``sweeps/<name>/results.parquet`` of the two sweep examples (``scripts/sweeps/*.toml``),
  shrunk so that the check takes minutes (b0_gp2: 3 bandwidths x 7 gain ratios, 63 runs;
  two_mass_mc: 8 draws, 16 runs) unless ``--full``, plus a PID-against-ADRC grid on the
  two-mass model (2 x 2 runs);
- ``export/<design>/``: the C export (``adrc-mj export``) of six designs (orders 1-3, both
  observers, both structures, positional and incremental, limits), compiled with
  ``cc -O2 -ffp-contract=off`` and run on a fixed 400-sample input sequence closed over a
  discrete integrator plant; its u per sample (C99 hex floats) in ``u.txt``.

``compare [--rename OLD=NEW ...] [--text PATTERN ...]`` prints the maximum absolute
difference of every numeric value in every file
(JSON leaves, CSV and Parquet columns, C outputs) and exits 0 only if every file exists in
both folders, has the same structure (keys, columns, row counts, strings) and every maximum
difference is 0.0 (NaN equal to NaN, inf to inf of the same sign). Excluded, and named in
the output: run times and timestamps (the JSON keys matching :data:`EXCLUDED`), and the
Parquet schema metadata; the generated C source text is reported as same or different, not
counted. A renamed quantity is declared with ``--rename [GLOB:]OLD=NEW`` (a JSON key or Parquet
column OLD of the baseline is compared with NEW of the new set, in the files whose relative
path matches GLOB (fnmatch; default every file): its values must still be equal), a reworded definition with ``--text PATTERN`` (a regular expression: string leaves
whose key matches may differ; each such difference is printed, not counted); both are
printed in the output.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import re
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: JSON keys (any depth) that hold run times or timestamps: not compared.
EXCLUDED = re.compile(r"^(runtime_s|seconds_per_point)$")

#: (name, compare arguments) of the compare runs; the ``full`` one only with --full.
COMPARES = [
    ("two_mass_pid", ["--seeds", "4", "--structures", "oADRC-A", "oADRC-B", "eADRC", "PID"]),
    ("gp2", ["--plant", "GP2", "--seeds", "2"]),
    ("gp2_incremental", ["--plant", "GP2", "--seeds", "2", "--form", "incremental",
                         "--rate-limit", "50"]),
]

#: (name, export arguments) of the exported designs.
EXPORTS = [
    ("o1_current", ["--structure", "oADRC-B", "--order", "1", "--b0", "1", "--omega-cl", "3",
                    "--k-eso", "8"]),
    ("o2_predictive", ["--structure", "oADRC-A1", "--order", "2", "--b0", "1.5",
                       "--omega-cl", "4", "--k-eso", "6", "--observer", "predictive"]),
    ("e2_limits", ["--structure", "eADRC", "--order", "2", "--b0", "1", "--omega-cl", "3",
                   "--k-eso", "8", "--u-min", "-2", "--u-max", "2", "--rate-limit", "40"]),
    ("o3_incremental", ["--structure", "oADRC-B", "--order", "3", "--b0", "2",
                        "--omega-cl", "2.5", "--k-eso", "5", "--form", "incremental",
                        "--u-min", "-1.5", "--u-max", "1.5"]),
    ("e1_incr_pred", ["--structure", "eADRC", "--order", "1", "--b0", "0.5", "--omega-cl",
                      "5", "--k-eso", "4", "--form", "incremental", "--observer",
                      "predictive", "--rate-limit", "30", "--u-max", "3"]),
    ("o2_float", ["--structure", "oADRC-B", "--order", "2", "--b0", "1", "--omega-cl", "3",
                  "--k-eso", "8", "--precision", "float"]),
]


def _run(cmd: list[str], source: Path) -> None:
    """Run ``cmd`` in ``source`` (``python -m`` imports the package of the working folder
    first) with the package of ``source`` first on the path."""
    env = {**os.environ, "PYTHONPATH": str(source), "OMP_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    print("  $", " ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, env=env, cwd=source, check=True, stdout=subprocess.DEVNULL)


def _cli(source: Path) -> list[str]:  # noqa: ARG001  (the tree comes in by PYTHONPATH)
    return [sys.executable, "-m", "adrc_mj.cli"]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _write_toml(spec: dict[str, Any], path: Path) -> None:
    lines = []
    for table, entries in spec.items():
        lines.append(f"[{table}]")
        lines += [f"{json.dumps(k) if '.' in k else k} = {_toml_value(v)}"
                  for k, v in entries.items()]
        lines.append("")
    path.write_text("\n".join(lines))


def _sweep_specs(source: Path, full: bool) -> dict[str, dict[str, Any]]:
    specs = {p.stem: tomllib.loads(p.read_text())
             for p in sorted((source / "scripts" / "sweeps").glob("*.toml"))}
    if not full:
        specs["b0_gp2"]["grid"]["controller.omega_cl"] = {"log": [1.0, 10.0, 3]}
        specs["b0_gp2"]["grid"]["plant.gain_ratio"] = {"log": [0.1, 10.0, 7]}
        specs["two_mass_mc"]["random"]["samples"] = 8
    specs["pid_two_mass"] = {
        "study": {"name": "pid-two-mass", "plant": "two_mass", "duration": 8.0, "seed": 7,
                  "chunk_size": 2},
        "grid": {"controller.structure": ["PID", "oADRC-B"],
                 "plant.load_inertia": {"linear": [0.8, 1.2, 2]}}}
    return specs


_HARNESS = r"""
#include <stdio.h>
#include <math.h>
#include "NAME.h"
int main(void) {
    NAME_state st; NAME_init(&st);
    T y = 0, u = 0, rd[4] = {0, 0, 0, 0};
    for (int k = 0; k < 400; ++k) {
        T t = (T)k * (T)0.01;
        T r = (k < 200) ? (T)1 : (T)-0.5;
        rd[0] = (T)cos(t); rd[1] = (T)-sin(t); rd[2] = (T)-cos(t);
        int rc = NAME_step(&st, r, y + (T)(0.001 * sin(7.0 * k)), rd, &u);
        printf("%d %a\n", rc, (double)u);
        y = y + (T)0.01 * u;
    }
    return 0;
}
"""


def _export(out: Path, source: Path) -> None:
    for name, args in EXPORTS:
        folder = out / "export" / name
        folder.mkdir(parents=True)
        _run([*_cli(source), "export", *args, "--name", "ctl", "--out", str(folder)], source)
        t = "float" if "float" in args else "double"
        (folder / "main.c").write_text(_HARNESS.replace("NAME", "ctl").replace("T ", f"{t} ")
                                       .replace("(T)", f"({t})"))
        exe = folder / "run"
        subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-o", str(exe),
                        str(folder / "main.c"), str(folder / "ctl.c"), "-lm"], check=True)
        (folder / "u.txt").write_text(subprocess.run([str(exe)], check=True, text=True,
                                                     capture_output=True).stdout)
        exe.unlink()


def generate(out: Path, source: Path, full: bool) -> None:
    """Write every output into ``out`` (which must not exist)."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    where = subprocess.run([sys.executable, "-c", "import adrc_mj; print(adrc_mj.__file__)"],
                           env=env, cwd=source, check=True, capture_output=True,
                           text=True).stdout.strip()
    if not Path(where).resolve().is_relative_to(source):
        raise SystemExit(f"PYTHONPATH={source} imports adrc_mj from {where}, not from there")
    out.mkdir(parents=True)
    cli = _cli(source)
    compares = COMPARES + ([("default", [])] if full else [])
    for name, args in compares:
        d = out / "compare" / name
        d.mkdir(parents=True)
        _run([*cli, "compare", *args, "--json", str(d / "compare.json"), "--csv",
              str(d / "compare.csv"), "--png", str(d / "compare.png"), "--rrd",
              str(d / "compare.rrd")], source)
        for extra in ("compare.png", "compare.rrd"):
            (d / extra).unlink(missing_ok=True)
    for name, spec in _sweep_specs(source, full).items():
        d = out / "sweeps" / name
        d.mkdir(parents=True)
        _write_toml(spec, d / "spec.toml")
        _run([*cli, "sweep", str(d / "spec.toml"), "--out", str(d / "study"),
              "--no-progress"], source)
    _export(out, source)
    _run([*cli, "paper", "--out", str(out / "paper")], source)


# --- comparing -------------------------------------------------------------------------


def _number_diff(a: Any, b: Any) -> float | None:
    """|a - b| of two numbers (0 for equal NaNs and equal infinities), None if not numbers."""
    numeric = (int, float)
    if isinstance(a, bool) or isinstance(b, bool) or not (isinstance(a, numeric)
                                                          and isinstance(b, numeric)):
        return None
    a, b = float(a), float(b)
    if math.isnan(a) and math.isnan(b) or a == b:
        return 0.0
    return math.inf if math.isnan(a) or math.isnan(b) else abs(a - b)


def _json_leaves(o: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(o, dict):
        for k, v in o.items():
            if not EXCLUDED.search(str(k)):
                yield from _json_leaves(v, f"{path}/{k}")
    elif isinstance(o, list):
        for i, v in enumerate(o):
            yield from _json_leaves(v, f"{path}[{i}]")
    else:
        yield path, o


def _renamed(key: str, renames: dict[str, str]) -> str:
    """``key`` with each renamed JSON key segment (``/OLD``) or Parquet column (``OLD[``)."""
    for old, new in renames.items():
        key = re.sub(rf"(?:(?<=/)|^){re.escape(old)}(?=/|\[|$)", new, key)
    return key


def _compare_leaves(a: dict[str, Any], b: dict[str, Any], renames: dict[str, str],
                    texts: list[re.Pattern[str]]) -> tuple[float, list[str]]:
    worst, problems = 0.0, []
    a = {_renamed(key, renames): value for key, value in a.items()}
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            problems.append(f"{key}: only in {'baseline' if key in a else 'new'}")
            continue
        d = _number_diff(a[key], b[key])
        if d is None:
            if a[key] != b[key] and any(p.search(key) for p in texts):
                print(f"text     {key}: reworded (--text)")
            elif a[key] != b[key]:
                problems.append(f"{key}: {a[key]!r} != {b[key]!r}"[:200])
        elif d > worst or math.isnan(d):
            worst = d
    return worst, problems


def _json(path: Path) -> dict[str, Any]:
    return dict(_json_leaves(json.loads(path.read_text())))


def _csv(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i, line in enumerate(path.read_text().splitlines()):
        for j, cell in enumerate(line.split(",")):
            try:
                out[f"{i},{j}"] = float(cell)
            except ValueError:
                out[f"{i},{j}"] = cell
    return out


def _parquet(path: Path) -> dict[str, Any]:
    import pyarrow.parquet as pq

    table = pq.read_table(path).to_pydict()
    return {f"{col}[{i}]": v for col, values in table.items() for i, v in enumerate(values)}


def _c_output(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for i, line in enumerate(path.read_text().splitlines()):
        rc, u = line.split()
        out[f"rc[{i}]"], out[f"u[{i}]"] = int(rc), float.fromhex(u)
    return out


READERS = {".json": _json, ".csv": _csv, ".parquet": _parquet, ".txt": _c_output}


def _renames_of(rel: Path, renames: list[str]) -> dict[str, str]:
    """The ``OLD -> NEW`` of the ``[GLOB:]OLD=NEW`` declarations that apply to file ``rel``."""
    out = {}
    for declared in renames:
        glob, _, pair = declared.rpartition(":")
        old, new = pair.split("=", 1)
        if not glob or fnmatch.fnmatch(str(rel), glob):
            out[old] = new
    return out


def compare(base: Path, new: Path, renames: list[str] | None = None,
            texts: list[str] | None = None) -> int:
    """Print the maximum difference per file; 0 if all are 0.0 and the structures agree
    (after the declared ``renames`` OLD -> NEW; string leaves matching ``texts`` may
    differ)."""
    renames, patterns = renames or [], [re.compile(t) for t in texts or []]
    files = sorted({p.relative_to(base) for p in base.rglob("*") if p.suffix in READERS} |
                   {p.relative_to(new) for p in new.rglob("*") if p.suffix in READERS})
    files = [f for f in files if "chunks" not in f.parts and f.name != "study.json"]
    bad = 0
    print(f"excluded: JSON keys matching {EXCLUDED.pattern!r} (run times, timestamps); "
          "Parquet schema metadata; sweep chunk files and study.json (bookkeeping)")
    for declared in renames:
        print(f"renamed: {declared!r} (baseline OLD compared with new NEW, --rename)")
    for text in texts or []:
        print(f"reworded: string leaves whose key matches {text!r} may differ (--text)")
    for rel in files:
        a, b = base / rel, new / rel
        if not (a.exists() and b.exists()):
            print(f"MISSING  {rel}: only in {'baseline' if a.exists() else 'new'}")
            bad += 1
            continue
        worst, problems = _compare_leaves(READERS[rel.suffix](a), READERS[rel.suffix](b),
                                          _renames_of(rel, renames), patterns)
        ok = worst == 0.0 and not problems
        bad += not ok
        print(f"{'ok' if ok else 'DIFFERS':8} {rel}: max |difference| = {worst!r}"
              + (f"; {len(problems)} structural: {problems[:3]}" if problems else ""))
    for src in sorted(base.glob("export/*/ctl.[ch]")):
        other = new / src.relative_to(base)
        same = other.exists() and other.read_text() == src.read_text()
        print(f"info     {src.relative_to(base)}: C source text {'same' if same else 'differs'}")
    print(f"{len(files) - bad} of {len(files)} files equal (max difference 0.0)")
    return 0 if bad == 0 else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="write the outputs into OUT (a new folder)")
    g.add_argument("out", type=Path)
    g.add_argument("--source", type=Path, default=ROOT,
                   help="source tree whose adrc_mj package runs (default: this checkout)")
    g.add_argument("--full", action="store_true",
                   help="the default compare and the sweep examples unshrunk (slow)")
    c = sub.add_parser("compare", help="compare two folders written by generate")
    c.add_argument("baseline", type=Path)
    c.add_argument("new", type=Path)
    c.add_argument("--rename", action="append", default=[], metavar="[GLOB:]OLD=NEW",
                   help="a JSON key or Parquet column renamed from OLD to NEW in the files "
                        "matching GLOB (repeatable)")
    c.add_argument("--text", action="append", default=[], metavar="PATTERN",
                   help="regular expression of keys whose strings may differ (repeatable)")
    args = parser.parse_args()
    if args.command == "generate":
        generate(args.out.resolve(), args.source.resolve(), args.full)
        return 0
    return compare(args.baseline, args.new, args.rename, args.text)


if __name__ == "__main__":
    sys.exit(main())
