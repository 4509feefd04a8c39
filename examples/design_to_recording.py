"""From a design to a recording: tune an ADRC for the DC-motor joint, run it on the MuJoCo
plant, check the run, write a rerun recording and a table, and read the recording back.

    python examples/design_to_recording.py [OUT_DIR]

Open the recording with `adrc-mj replay OUT_DIR/dc_motor.rrd`.
"""

import sys
from pathlib import Path

from adrc_mj import simulate, tune
from adrc_mj.simulation import metrics
from adrc_mj.io import recording
from adrc_mj.plants import MujocoPlant
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, StepDisturbance

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs")
ts = 1e-3

# 1. the plant: the bundled SRV02-class servo, shaft angle in rad, voltage in V (+-10 V)
plant = MujocoPlant("dc_motor", output="angle", control_dt=ts)

# 2. the design: the assistant's highest bandwidth with 45 deg phase margin, 6 dB gain
#    margin and at most 0.1 V of u noise from a 4096-count encoder
encoder = SensorModel(resolution=2 * 3.141592653589793 / 4096)
report = tune(plant, order=2, u_noise_std=0.1, sensor=encoder)
print(report.format())

# 3. a scenario: a 1 rad step (filtered), a 0.1 N m load step at 1 s, the encoder
scenario = Scenario(FilteredStep(1.0, tau=0.05, filter_order=2), duration=2.0,
                    disturbance=StepDisturbance(times=(1.0,), amplitudes=(0.1,)),
                    sensor=encoder)

# 4. oADRC case B and eADRC with the same tuning (they share G_FB, hence the margins)
runs = [simulate(report.controller(label), plant, scenario) for label in ("oADRC-B", "eADRC")]
for traj in runs:
    print(f"{traj.label:8s} IAE(0-1 s) = {metrics.iae(traj, (0.0, 1.0)):.4f} rad s, "
          f"load-step peak = {metrics.disturbance_peak(traj, 1.0):.4f} rad")

# 5. the recording (rerun .rrd, written atomically) and the same runs as one table
path = recording.record(runs, out / "dc_motor.rrd", units={"y": "rad", "u": "V"})
table = runs[0].to_pandas()
print(f"wrote {path}; {len(recording.load(path))} runs read back; "
      f"table of {len(table)} samples x {table.shape[1]} columns, u in {table.attrs['units']['u']}")
