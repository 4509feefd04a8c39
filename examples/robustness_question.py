"""A robustness question: up to which gain error b / b0 does eADRC stay stable on GP2 at
omega_cl = 3 rad/s, k_eso = 8? The linear answer is the loop's gain margin; a small
simulated sweep of b / b0 around it checks it.

    python examples/robustness_question.py [OUT_DIR]
"""

import sys

import numpy as np

from adrc_mj import ErrorADRC
from adrc_mj.linear import analysis
from adrc_mj.plants import paper_plant
from adrc_mj.studies.sweep import run_study, spec_from_dict

out = sys.argv[1] if len(sys.argv) > 1 else "runs/robustness"
ts = 1e-3

# linear answer: the plant gain b may grow by the gain margin (a ratio) before instability
margins = analysis.loop_analysis(paper_plant("GP2", ts),
                                 ErrorADRC(2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=ts))
print(f"linear model: gain margin {margins.gain_margin:.3f}, so stable for b / b0 < "
      f"{margins.gain_margin:.3f}")

# simulated answer: b / b0 at 0.8x, 0.95x, 1.05x and 1.25x the gain margin, 8 s runs
ratios = [float(f * margins.gain_margin) for f in (0.8, 0.95, 1.05, 1.25)]
table = run_study(spec_from_dict({
    "study": {"name": "gain-margin-check", "plant": "GP2", "duration": 8.0, "ts": ts},
    "fixed": {"controller.structure": "eADRC", "controller.omega_cl": 3.0,
              "controller.k_eso": 8.0},
    "grid": {"plant.gain_ratio": ratios}}), out, progress=False)
for ratio, status in zip(table["plant.gain_ratio"], table["status"]):
    side = "below" if ratio < margins.gain_margin else "above"
    print(f"b / b0 = {ratio:.3f} ({side} the gain margin): {status}")
stable = np.asarray(table["status"]) == "ok"
print("simulation agrees with the margin:",
      bool(np.all(stable == (np.asarray(ratios) < margins.gain_margin))))
