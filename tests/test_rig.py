"""Any MJCF as a plant: the named refusals, the bundled rigs through the rig path (identical
physics, FD b0 and linear model), and compare / tune on two MJCF files the project did not
write (gymnasium's reacher and swimmer), checked against the loop's physics."""

import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from adrc_mj import compare
from adrc_mj.plants import MujocoPlant
from adrc_mj.user_model import user_model

ASSETS = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets"
REACHER, SWIMMER, PENDULUM = (str(ASSETS / f"{n}.xml") for n in
                              ("reacher", "swimmer", "inverted_pendulum"))


@pytest.mark.parametrize("args,match", [
    (dict(model="missing.xml", output="j"), "cannot load MJCF file 'missing.xml'"),
    (dict(model=REACHER, output="joint0"), "actuator must be given: .* has 2 actuators: "
                                           "'#0' \\(drives joint 'joint0'\\)"),
    (dict(model=REACHER, output="joint0", actuator="elbow"), "actuator must name an actuator"),
    (dict(model=REACHER, output="wrist:angle", actuator=0), "output must name a joint .*'joint0'"),
    (dict(model=REACHER, output="joint0:torque", actuator=0), "kind 'torque'"),
    (dict(model=REACHER, output="joint0", actuator=0, load_joint="x"), "load_joint must name"),
    (dict(model=REACHER, output="target_x", actuator="#0", control_dt=0.01), "does not move the output joint"),
    (dict(model=str(ASSETS / "ant.xml"), output="root", actuator=0), "is a free joint"),
    (dict(model=PENDULUM, output="hinge", control_dt=0.02), "unstable at rest .*4.5"),
])
def test_bad_rigs_are_refused_by_name_before_anything_runs(args, match):
    with pytest.raises(ValueError, match=match):
        MujocoPlant(args.pop("model"), **args)


def test_a_file_that_is_not_mjcf_is_refused(tmp_path):
    (tmp_path / "x.xml").write_text("<robot name='urdf?'><link/></robot>")
    with pytest.raises(ValueError, match="cannot load MJCF file"):
        MujocoPlant(tmp_path / "x.xml", output="j")


def test_an_unstable_rig_runs_when_allowed():
    plant = MujocoPlant(PENDULUM, output="hinge", control_dt=0.02, allow_unstable=True)
    assert plant.output == "hinge:angle" and len(plant._fd.unstable_poles) == 1
    assert plant.nominal_b0 < 0  # the cart pushed right tips the pole back


def test_the_bundled_two_mass_rig_through_the_rig_path():
    """By joint names the bundled file is the same physics bit for bit (u on the motor, the
    load torque on the named joint), with the FD b0, d gain and linear model."""
    bundled = MujocoPlant("two_mass", output="load_angle")
    rig = MujocoPlant("two_mass", output="load:angle", actuator="motor", load_joint="load")
    u = np.sin(np.arange(300) * 0.05)
    d = np.where(np.arange(300) > 150, 0.05, 0.0)
    ys = [(bundled.step(a, b), rig.step(a, b)) for a, b in zip(u, d)]
    assert all(a == b for a, b in ys) and abs(ys[-1][0]) > 1e-3
    assert bundled.outputs()["motor_speed"] == rig.outputs()["motor:speed"]
    assert rig.nominal_b0 == pytest.approx(bundled.nominal_b0, rel=0.01)
    assert rig.disturbance_gain == pytest.approx(bundled.disturbance_gain, rel=0.01)
    w = np.logspace(-1, math.log10(300.0), 100)
    for input in ("u", "d"):
        G, Gr = bundled.linear_model(input), rig.linear_model(input)
        assert np.abs(Gr(1j * w) / G(1j * w) - 1).max() < 0.02
    on_motor = MujocoPlant("two_mass", output="load:angle", actuator="motor",
                           load_joint="motor")
    assert [on_motor.step(0.0, 0.05) for _ in range(50)][-1] != \
        [rig.step(0.0, 0.05) for _ in range(50)][-1]


@pytest.mark.parametrize("file,actuator,output,ts", [
    (REACHER, "joint0", "joint0", 0.01), (SWIMMER, "#0", "motor1_rot:angle", 0.01)])
def test_compare_on_third_party_rigs_tracks_and_rejects_the_load(file, actuator, output, ts):
    """The assistant's tuning from the FD model, run by compare on the rig: a stable loop
    whose ADRC brings the output to the step (integral action: no steady error) and back
    after the load step."""
    cfg = compare.resolve(compare.CompareConfig(
        model_file=file, actuator=actuator, output=output, ts=ts, seeds=1,
        structures=("eADRC",), duration=3.0, step_times=(0.1,), step_levels=(0.2,),
        load_times=(1.5,)))
    assert cfg.report is not None and cfg.report.phase_margin_deg >= 45.0
    result = compare.run(cfg)
    traj = result.trajectories["eADRC"]
    assert result.margins["stable"]
    before_load = (traj.t > 1.2) & (traj.t < 1.5)
    assert abs(traj.e[before_load]).max() < 0.05 * 0.2  # near the step level (5 %)
    peak = abs(traj.e[traj.t > 1.5]).max()
    assert peak > 2 * abs(traj.e[before_load]).max()  # the load did push the output
    assert abs(traj.e[-10:]).max() < 0.5 * peak  # and the loop brings it back
    assert traj.config["plant"]["actuator"] in ("#0",)
