"""The two-mass rig's full parameter set, identified from one 20 s log of a hidden rig.

Hidden rig: load inertia x1.2, motor inertia x0.9, shaft stiffness x0.8, shaft damping x1.5,
Coulomb friction x1.5, viscous damping x1.3, input delay 1.5 ms; the armature resistance and
the amplifier gain at their nominal values (on a real bench: an ohmmeter and the amplifier's
calibration); 4096-count encoders on both shafts, 2e-4 rad noise; `adrc-mj excite`'s
default 20 s plan.

- the six mechanical parameters and the delay: each estimate against the truth and its
  interval, the identifiable combination of the strongly correlated pair (load inertia and
  stiffness: sqrt(stiffness / inertia)) against the hidden rig's; then the ADRC tuned on the
  calibrated twin (calibrated.xml's values; adrc_mj.tune with the registry's DESIGN_TARGETS)
  is checked on the hidden rig with adrc_mj.linear.analysis.loop_analysis;
- all nine: the log cannot separate them. Scaling every inertia, the shaft's stiffness
  and damping, the friction and the amplifier gain by c, the viscous damping to
  c B + (c - 1) N^2 K^2 / R (or the resistance by 1/c instead of the gain) leaves the
  motion unchanged, so the fit must name them as not identified.

Writes scripts/identify_two_mass_full_results.json.

    nice -n 10 .venv/bin/python scripts/identify_two_mass_full.py
    nice -n 10 .venv/bin/python scripts/identify_two_mass_full.py --max-correlation 0.999 --skip-nine
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import adrc_mj
from adrc_mj.linear.analysis import loop_analysis
from adrc_mj.core.atomic import atomic_file
from adrc_mj.identification import bench, calibrate, fit, plan
from adrc_mj.plants import MujocoPlant
from adrc_mj.studies.registry import DESIGN_TARGETS

FACTORS = {"inertia": 1.2, "motor_inertia": 0.9, "stiffness": 0.8, "shaft_damping": 1.5,
           "friction": 1.5, "damping": 1.3}
#: Optimiser iterations per case (the nine-parameter problem is degenerate: it would wander
#: along the flat direction until any limit; 20 bounds its cost).
MAX_ITERS = {"identifiable": 50, "degenerate": 20}
ALL = ["inertia", "motor_inertia", "stiffness", "shaft_damping", "friction", "damping",
       "resistance", "gain", "delay"]


def estimates(result, rig):
    rows = []
    for e in result.estimates:
        covered = abs(e.value - rig.truth[e.name]) <= e.half_width
        rows.append({"name": e.name, "truth": rig.truth[e.name], "value": e.value,
                     "half_width": e.half_width if math.isfinite(e.half_width) else "inf",
                     "identified": e.identified, "reason": e.reason, "covered": covered})
        print(f"  {e.name:14s} truth {rig.truth[e.name]:.6g}  fitted {e.value:.6g} +- "
              f"{e.half_width:.3g}  {'covered' if covered else 'MISSED'}  "
              f"{'identified' if e.identified else 'not identified: ' + e.reason}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--max-correlation", type=float, default=0.95,
                        help="identify's correlation limit (its default 0.95)")
    parser.add_argument("--skip-nine", action="store_true", help="only the first case")
    args = parser.parse_args()
    rig = bench.hidden_rig("two_mass", FACTORS, delay=1.5e-3)
    log = bench.bench_log(rig, plan.excitation("two_mass", duration=20.0).u, 1e-3, seed=0)
    out = {"factors": FACTORS, "delay": 1.5e-3, "max_correlation": args.max_correlation,
           "cases": {}}
    for label, free in (("six mechanical and the delay (resistance and gain known)",
                         [p for p in ALL if p not in ("resistance", "gain")]),
                        ("all nine", ALL))[: 1 if args.skip_nine else 2]:
        t = time.perf_counter()
        result = fit.identify(log, model="two_mass", params=free,
                              max_correlation=args.max_correlation,
                              max_iters=MAX_ITERS["degenerate" if len(free) == 9 else
                                                  "identifiable"])
        print(f"{label}: {time.perf_counter() - t:.0f} s, {result.evaluations} rollouts, "
              f"held-out NRMSE {result.nrmse_holdout}", flush=True)
        combos = [{"name": c.name, "kept": c.kept, "derived": c.derived, "value": c.value,
                   "half_width": c.half_width, "pair_correlation": c.pair_correlation,
                   "kept_correlation": c.kept_correlation, "identified": c.identified,
                   "truth": rig.truth[c.kept] ** c.powers[0] * rig.truth[c.derived]
                   ** c.powers[1]} for c in result.combinations]
        for c in combos:
            print(f"  combination {c['name']}: {c['value']:.6g} +- {c['half_width']:.3g} "
                  f"(truth {c['truth']:.6g}), r(pair) {c['pair_correlation']:+.3f}, "
                  f"r(kept, c) {c['kept_correlation']:+.3f}, identified {c['identified']}")
        case = {"estimates": estimates(result, rig), "combinations": combos,
                "seconds": result.seconds,
                "iterations": result.iterations, "rollouts": result.evaluations,
                "nrmse_holdout": result.nrmse_holdout}
        if "resistance" not in free:  # the twin holds the identified values only
            twin = calibrate.calibrated_plant(result, "load_angle")
            with tempfile.TemporaryDirectory() as folder:
                hidden = rig.plant("load_angle", folder)
            report = adrc_mj.tune(twin, targets=DESIGN_TARGETS)
            m = loop_analysis(hidden, report.controller("eADRC"))
            nominal = MujocoPlant("two_mass", output="load_angle")  # the uncalibrated model
            base = adrc_mj.tune(nominal, targets=DESIGN_TARGETS)
            mb = loop_analysis(hidden, base.controller("eADRC"))
            case["loop_tuned_on_the_nominal_model"] = {
                "tuning": {"order": base.order, "omega_cl": base.omega_cl, "k_eso": base.k_eso,
                           "b0": base.b0},
                "hidden": {"stable": mb.stable, "pm_deg": mb.phase_margin_deg,
                           "gm_db": 20 * math.log10(mb.gain_margin)}}
            print(f"  tuned on the nominal model instead: hidden rig PM "
                  f"{mb.phase_margin_deg:.2f} deg, GM {20 * math.log10(mb.gain_margin):.2f} dB")
            case["loop"] = {"tuning": {"order": report.order, "omega_cl": report.omega_cl,
                                       "k_eso": report.k_eso, "b0": report.b0},
                            "twin": {"pm_deg": report.phase_margin_deg,
                                     "gm_db": report.gain_margin_db},
                            "hidden": {"stable": m.stable, "pm_deg": m.phase_margin_deg,
                                       "gm_db": 20 * math.log10(m.gain_margin)},
                            "b0_twin": twin.nominal_b0, "b0_hidden": hidden.nominal_b0}
            print(f"  tuned on the twin: {case['loop']['tuning']}; twin PM "
                  f"{report.phase_margin_deg:.2f} deg GM {report.gain_margin_db:.2f} dB; hidden "
                  f"rig: stable {m.stable}, PM {m.phase_margin_deg:.2f} deg, GM "
                  f"{20 * math.log10(m.gain_margin):.2f} dB (targets 45 deg, 6 dB)")
        out["cases"][label] = case
    out["load_average"] = os.getloadavg()
    suffix = "" if args.max_correlation == 0.95 else f"_corr{args.max_correlation:g}"
    path = Path(__file__).with_name(f"identify_two_mass_full{suffix}_results.json")
    with atomic_file(path) as tmp:
        tmp.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
