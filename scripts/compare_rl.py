"""ADRC (three structures), PID and the SAC policy on the same seeds and scenarios.

See :mod:`adrc_mj.studies.baseline` for the controllers and scenarios. Writes ``--out`` (JSON: every
run's metrics, the policy's training meta, the machine load), ``--figure`` (PNG: seed 0,
y and u of every controller in each scenario) and ``--robust-figure`` (PNG: the b / b0 map
and the Monte Carlo's IAE distribution under plant variation, ``--draws`` draws),
atomically, and prints the Markdown tables.

    nice -n 10 .venv/bin/python scripts/compare_rl.py --seeds 5 --draws 100
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from adrc_mj.studies import baseline
from adrc_mj.core.atomic import atomic_file
from adrc_mj.agents.mlp import MLPPolicy

HERE = Path(__file__).resolve().parent
COLORS = {"oADRC-A": "tab:blue", "oADRC-B": "tab:orange", "eADRC": "tab:green",
          "PID": "tab:purple", "SAC": "tab:red"}


def figure(path: str, kept: dict, seeds: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(baseline.SCENARIOS), figsize=(14, 8.5), sharex=True)
    for j, name in enumerate(baseline.SCENARIOS):
        ax_y, ax_e, ax_u = axes[:, j]
        first = kept.get((name, baseline.LABELS[0]))
        if first is not None:
            ax_y.plot(first.t, first.r, "k--", lw=1, label="r")
        for label in ("SAC", *baseline.LABELS[:-1]):  # SAC drawn first, beneath the others
            traj = kept.get((name, label))
            if traj is None:
                continue
            kw = dict(color=COLORS[label], lw=0.9, label=label)
            ax_y.plot(traj.t, traj.y, **kw)
            ax_e.plot(traj.t, traj.e, **kw)
            ax_u.step(traj.t, traj.u, where="post", **kw)
        ax_y.set_title(f"{name} (seed 0)", fontsize=10)
        ax_e.set_ylim(-0.12, 0.12)
        ax_u.set_ylim(-10.5, 10.5)
        ax_u.set_xlabel("t (s)")
        for ax in (ax_y, ax_e, ax_u):
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("load angle y (rad)")
    axes[1, 0].set_ylabel("e = r - y (rad, clipped at 0.12)")
    axes[2, 0].set_ylabel("u (V)")
    handles, names = axes[0, 0].get_legend_handles_labels()
    order = [names.index(n) for n in ("r", *baseline.LABELS) if n in names]
    axes[0, 0].legend([handles[i] for i in order], [names[i] for i in order], fontsize=8,
                      loc="center right")
    fig.suptitle(f"two-mass rig: ADRC and PID at 1 ms, SAC policy at 10 ms; table over "
                 f"{seeds} seeds in README", fontsize=11)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def robust_figure(path: str, rows: list[dict]) -> None:
    """Left: step-window IAE against b / b0 at the nominal designs (runs that are not ok
    drawn as crosses on the top edge); right: the Monte Carlo's empirical distribution of
    the IAE (runs that are not ok ranked worst: the curve stops below 1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_b, ax_mc) = plt.subplots(1, 2, figsize=(13, 4.6))
    finite = [r["iae"] for r in rows if r["status"] == "ok"]
    top = max(finite) * 2.0
    for j, label in enumerate(baseline.LABELS):
        runs = sorted((r for r in rows if r["study"] == "b0 map" and r["controller"] == label),
                      key=lambda r: r["gain_ratio"])
        ratio = np.array([r["gain_ratio"] for r in runs])
        ok = np.array([r["status"] == "ok" for r in runs])
        iae = np.array([r["iae"] if r["status"] == "ok" else np.nan for r in runs])
        ax_b.loglog(ratio, iae, "o-", ms=3, color=COLORS[label], label=label)
        ax_b.plot(ratio[~ok], np.full((~ok).sum(), top * 1.3**j), "x", color=COLORS[label],
                  ms=6)  # one row of crosses per controller
        mc = [r for r in rows if r["study"] == "Monte Carlo" and r["controller"] == label]
        ranked = baseline._ranked_iae(mc)
        n, done = len(ranked), ranked[np.isfinite(ranked)]
        ax_mc.step(np.r_[done[:1], done], np.arange(done.size + 1) / n, where="post",
                   color=COLORS[label], label=f"{label} ({done.size}/{n} ok)")
    ax_b.axvline(1.0, color="k", lw=0.6, ls=":")
    ax_b.set_xlabel("b / b0 (the plant receives ratio * u)")
    ax_b.set_ylabel("IAE of the step window 0-1.5 s (rad s)")
    ax_b.set_title("two-mass b / b0 map at each nominal design (x: not ok)", fontsize=10)
    ax_mc.set_xscale("log")
    ax_mc.set_xlabel("IAE of the step window 0-1.5 s (rad s)")
    ax_mc.set_ylabel("fraction of draws (not ok: never reached)")
    ax_mc.set_title("two-mass Monte Carlo (the robustness study's draws)", fontsize=10)
    for ax in (ax_b, ax_mc):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default=str(HERE / "sac_two_mass.npz"))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", default=str(HERE / "compare_rl.json"))
    p.add_argument("--figure", default=str(HERE / "compare_rl.png"))
    p.add_argument("--draws", type=int, default=100, help="Monte Carlo draws (default 100)")
    p.add_argument("--robust-figure", default=str(HERE / "compare_rl_robustness.png"))
    args = p.parse_args()
    start, load = time.monotonic(), os.getloadavg()
    rows, kept = baseline.run(args.policy, seeds=args.seeds)
    robust = baseline.run_robustness(args.policy, draws=args.draws)
    wall = time.monotonic() - start
    meta = MLPPolicy.load(args.policy).meta
    doc = {"seeds": args.seeds, "wall_s": round(wall, 1), "load_at_start": load,
           "load_at_end": os.getloadavg(), "nproc": os.cpu_count(),
           "draws": args.draws, "policy": {k: v for k, v in meta.items() if k != "curve"},
           "runs": rows, "robustness": robust}
    with atomic_file(args.out) as tmp:
        tmp.write_text(json.dumps(doc, indent=1, default=lambda v: None if not np.isfinite(v)
                                  else float(v)) + "\n")
    figure(args.figure, kept, args.seeds)
    robust_figure(args.robust_figure, robust)
    print(baseline.table(rows))
    print()
    print(baseline.robustness_table(robust))
    print(f"\n{len(rows)} + {len(robust)} runs in {wall:.0f} s, load {load[0]:.1f} -> {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores; policy {args.policy} ({meta.get('steps')} steps); "
          f"wrote {args.out}, {args.figure}, {args.robust_figure}")


if __name__ == "__main__":
    main()
