"""A study from Python: closed-loop bandwidth against the amplifier's gain error b / b0 on
the paper's GP2 = 1/(s+1)^2, for oADRC case A and eADRC, on the batch engine.

    python examples/sweep_from_python.py [OUT_DIR]

The same study as a TOML file runs with `adrc-mj sweep SPEC.toml --out DIR`.
"""

import sys

from adrc_mj.studies.sweep import read_results, run_study, spec_from_dict

out = sys.argv[1] if len(sys.argv) > 1 else "runs/sweep"

spec = spec_from_dict({
    # GP2, 4 s runs at 1 ms: the default scenario of the paper's plants (a filtered unit
    # step at 0 s; its load step and noise come later than 4 s)
    "study": {"name": "b0-vs-bandwidth", "plant": "GP2", "duration": 4.0, "ts": 0.001},
    "fixed": {"controller.k_eso": 8.0},
    # 2 x 2 x 3 = 12 runs (the last axis varies fastest)
    "grid": {"controller.structure": ["oADRC-A", "eADRC"],
             "controller.omega_cl": [2.0, 4.0],
             "plant.gain_ratio": {"log": [0.5, 2.0, 3]}},
})
run_study(spec, out, progress=False)         # a second call with the same folder resumes

# the table: one row per run, parameters, metrics (iae, overshoot, ...) and status
table, _ = read_results(out)
print(table.pivot_table(index=["controller.structure", "controller.omega_cl"],
                        columns="plant.gain_ratio", values="iae").round(4))
print("statuses:", table["status"].value_counts().to_dict())
