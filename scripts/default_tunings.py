"""Metrics that the default tunings reach, as quoted in the README.

1. Each gymnasium env on its default task, driven by ADRC (oADRC-A, oADRC-B, eADRC) and PID
   policies at ``adrc_mj.studies.registry.default_tuning`` (the tuning assistant's design for
   ``adrc_mj.studies.registry.DESIGN_TARGETS``), averaged over seeds 0-4.
2. The MuJoCo plants in closed loop through ``simulate`` (the configurations of the
   closed-loop tests of tests/test_mujoco_plant.py: DC-motor speed with order 1, angle and
   two-mass load angle with order 2), one noise-free run each.

Writes ``scripts/default_tunings.json`` and prints markdown tables with the configuration.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import adrc_mj  # noqa: F401  (registers the envs)
from adrc_mj import OutputADRC, simulate
from adrc_mj.simulation import metrics
from adrc_mj.envs import ENV_MODELS
from adrc_mj.envs.tasks import TASKS
from adrc_mj.plants import MujocoPlant
from adrc_mj.agents.policies import ADRCPolicy, PIDPolicy, run_episode
from adrc_mj.studies.registry import default_tuning
from adrc_mj.simulation.signals import FilteredStep, Scenario, StepDisturbance

OUT = Path(__file__).with_name("default_tunings.json")
SEEDS = range(5)


def _cell(value: float | None) -> str:
    return "never" if value is None or not math.isfinite(value) else f"{value:.3g}"


def env_metrics() -> dict[str, Any]:
    rows: dict[str, Any] = {}
    for env_id, model in ENV_MODELS.items():
        task = TASKS[model]
        t_load = task.load.times[0]
        tuning = default_tuning(env_id)
        rows[env_id] = {"tuning": {"rule": tuning.rule, "adrc": tuning.adrc_base.config(),
                                   "pid": tuning.pid_base and tuning.pid_base.config()},
                        "task": {"reference": repr(task.reference), "load": repr(task.load),
                                 "duration_s": task.duration}, "results": {}}
        for label in ("oADRC-A", "oADRC-B", "eADRC", "PID"):
            per_seed = []
            for seed in SEEDS:
                env = gym.make(env_id)
                policy = (PIDPolicy(tuning.pid(), env) if label == "PID"
                          else ADRCPolicy(tuning.adrc(label), env))
                traj = run_episode(env, policy, seed=seed)
                env.close()
                per_seed.append({
                    "iae": metrics.iae(traj, (0.0, t_load)),
                    "overshoot_pct": metrics.overshoot_pct(traj, (0.0, t_load)),
                    "disturbance_peak": metrics.disturbance_peak(traj, t_load),
                    "recovery_s": metrics.recovery_time(traj, t_load, band=0.1),
                    "u_std_last_0.5s": float(np.std(traj.u[traj.t > traj.t[-1] - 0.5])),
                })
            rows[env_id]["results"][label] = {
                key: float(np.mean([r[key] for r in per_seed])) for key in per_seed[0]}
    return rows


#: (plant, output, order, omega_cl, k_eso, step, load torque) of the plant closed loops.
PLANT_LOOPS = [("dc_motor", "speed", 1, 50.0, 5.0, 5.0, 0.2),
               ("dc_motor", "angle", 2, 30.0, 10.0, 1.0, 0.2),
               ("two_mass", "load_angle", 2, 6.0, 3.0, 1.0, 0.05)]


def plant_metrics() -> list[dict[str, Any]]:
    rows = []
    for name, output, order, w, k, step, load in PLANT_LOOPS:
        plant = MujocoPlant(name, output=output)
        ctrl = OutputADRC(order, plant.nominal_b0, w, k, plant.ts, u_min=plant.u_min,
                          u_max=plant.u_max)
        sc = Scenario(FilteredStep(step, tau=0.05 if name == "dc_motor" else 0.3,
                                   filter_order=order), 8.0,
                      disturbance=StepDisturbance((4.0,), (load,)))
        traj = simulate(ctrl, plant, sc)
        rows.append({"plant": name, "output": output, "order": order, "omega_cl": w,
                     "k_eso": k, "b0": plant.nominal_b0, "step": step, "load_Nm": load,
                     "iae": metrics.iae(traj, (0.0, 4.0)),
                     "overshoot_pct": metrics.overshoot_pct(traj, (0.0, 4.0)),
                     "settling_time_s": metrics.settling_time(traj, (0.0, 4.0)),
                     "u_peak_V": metrics.u_peak(traj),
                     "disturbance_peak": metrics.disturbance_peak(traj, 4.0),
                     "final_error": float(traj.e[-1])})
    return rows


def main() -> int:
    envs, plants = env_metrics(), plant_metrics()
    print("| env | controller | IAE (0 to load step) | overshoot % | load-step peak | "
          "recovery to 10 % (s) | std u, last 0.5 s (V) |\n|---|---|---|---|---|---|---|")
    for env_id, doc in envs.items():
        for label, r in doc["results"].items():
            print(f"| {env_id} | {label} | {_cell(r['iae'])} | {_cell(r['overshoot_pct'])} | "
                  f"{_cell(r['disturbance_peak'])} | {_cell(r['recovery_s'])} | "
                  f"{_cell(r['u_std_last_0.5s'])} |")
    for env_id, doc in envs.items():
        print(f"- {env_id}: {doc['tuning']['rule']}")
    print("\n| plant | output | order | omega_cl | k_eso | b0 | IAE (0-4 s) | overshoot % | "
          "t_s 2 % (s) | peak u (V) | load-step peak | final error |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in plants:
        print(f"| {r['plant']} | {r['output']} | {r['order']} | {r['omega_cl']} | "
              f"{r['k_eso']} | {r['b0']:.4g} | {_cell(r['iae'])} | {_cell(r['overshoot_pct'])}"
              f" | {_cell(r['settling_time_s'])} | {_cell(r['u_peak_V'])} | "
              f"{_cell(r['disturbance_peak'])} | {r['final_error']:.2g} |")
    OUT.write_text(json.dumps({"envs": envs, "plant_loops": plants}, indent=2,
                              default=lambda v: None) + "\n")
    print(f"\nwrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
