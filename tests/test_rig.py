"""Any MJCF as a plant: the named refusals, the bundled rigs through the rig path (identical
physics, FD b0 and linear model), and compare / tune on two MJCF files the project did not
write (gymnasium's reacher and swimmer), checked against the loop's physics."""

import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from adrc_mj.studies import compare
from adrc_mj.plants import MujocoPlant
from adrc_mj.studies.user_model import user_model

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
    (dict(model=REACHER, output="target_x", actuator="#0", control_dt=0.01),
     "does not move the output joint"),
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


def test_gym_make_runs_a_third_party_rig():
    """``gym.make(..., xml_file=, actuator=, output=)``: the env's true output is the rig's
    own plant driven by the same actions (no load)."""
    import gymnasium as gym

    import adrc_mj  # noqa: F401  (registers the envs)
    from adrc_mj.simulation.signals import StepDisturbance

    env = gym.make("adrc_mj/DCMotor-v0", xml_file=REACHER, actuator="joint0", output="joint0",
                   control_dt=0.01, load=StepDisturbance())
    env.reset(seed=0)
    plant = MujocoPlant(REACHER, actuator="joint0", output="joint0", control_dt=0.01)
    actions = np.linspace(-0.5, 0.5, 20)
    ys = [env.step(np.array([a]))[4]["y"] for a in actions]
    assert ys == [plant.step(float(a)) for a in actions]
    assert env.unwrapped.observation_names[-1] == "joint0:angle"
    with pytest.raises(ValueError, match="give both xml_file and output"):
        gym.make("adrc_mj/DCMotor-v0", actuator="joint0")


def test_a_small_sweep_on_a_third_party_rig(tmp_path):
    """``[study] model = {file, actuator, output}``: the spec round-trips, every run of the
    grid gets a row, a faster loop tracks better (IAE falls with omega_cl on a stable loop),
    and MJCF parameter overrides, which need the bundled layout, are refused by name."""
    from adrc_mj.studies.sweep import run_study
    from adrc_mj.studies.sweep.spec import spec_from_dict

    doc = {"study": {"name": "swimmer", "duration": 2.0, "ts": 0.01,
                     "model": {"file": SWIMMER, "actuator": "#0", "output": "motor1_rot"}},
           "fixed": {"controller.structure": "eADRC", "controller.order": 2,
                     "controller.k_eso": 4.0},
           "grid": {"controller.omega_cl": [4.0, 8.0]}}
    spec = spec_from_dict(doc)
    assert spec.plant == SWIMMER and spec_from_dict(spec.to_dict()) == spec
    table = run_study(spec, tmp_path / "out", workers=None, progress=False)
    assert len(table) == 2 and list(table["status"]) == ["ok", "ok"]
    assert table["iae"].iloc[1] < table["iae"].iloc[0]
    doc["grid"]["plant.load_inertia"] = [1e-3]
    with pytest.raises(ValueError, match="plant.load_inertia|load_inertia"):
        run_study(spec_from_dict(doc), tmp_path / "out2", workers=None, progress=False)
    with pytest.raises(ValueError, match="study.model must be a table"):
        spec_from_dict({**doc, "study": {**doc["study"], "model": {"file": SWIMMER}}})


def test_the_printed_chirp_check_tells_a_linear_rig_from_a_nonlinear_one():
    """reacher (joint damping and armature only: linear) matches its FD model to round-off;
    swimmer's quadratic fluid drag, zero at rest, is missing from the linear model; an
    unstable rig is not driven open loop."""
    import re

    from adrc_mj.studies.user_model import chirp_line

    def gain_error(line):
        return float(re.search(r"gain error ([0-9.e+-]+) dB", line).group(1))

    reacher = MujocoPlant(REACHER, actuator="joint0", output="joint0", control_dt=0.01)
    swimmer = MujocoPlant(SWIMMER, actuator="#0", output="motor1_rot", control_dt=0.01)
    assert gain_error(chirp_line(reacher)) < 1e-6 and gain_error(chirp_line(swimmer)) > 1.0
    pendulum = MujocoPlant(PENDULUM, output="hinge", control_dt=0.02, allow_unstable=True)
    assert "skipped" in chirp_line(pendulum)


def test_sweep_cli_takes_a_rig_instead_of_the_spec_model(tmp_path, capsys):
    """``adrc-mj sweep SPEC --model FILE --actuator A --output J``: the spec's runs on the rig;
    ``--model`` without ``--output`` is refused by name."""
    import pandas as pd

    from adrc_mj import cli

    (tmp_path / "s.toml").write_text('[study]\nname = "s"\nplant = "two_mass"\n'
                                     'duration = 1.0\nts = 0.01\n')
    argv = ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--model",
            REACHER, "--actuator", "joint0"]
    assert cli.main([*argv, "--output", "joint0"]) == 0
    table = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(table) == 1 and table["status"].iloc[0] == "ok"
    assert cli.main([*argv[:3], str(tmp_path / "out2"), *argv[4:]]) != 0
    assert "--output must name the rig's" in capsys.readouterr().err


def test_a_rig_driven_the_negative_way_gets_the_mirrored_design(tmp_path):
    """Reversing the motor's gear mirrors the loop (u -> -u): the same tuning with -b0 is the
    same closed loop, so the assistant must return it (its b0 takes the sign of the plant's
    high-frequency gain; no negated copy of the plant is needed)."""
    text = Path(REACHER).read_text()
    flipped = tmp_path / "reacher_reversed.xml"
    flipped.write_text(text.replace('gear="200.0" joint="joint0"', 'gear="-200.0" joint="joint0"'))
    designs, pids = [], []
    for path in (REACHER, str(flipped)):
        spec = user_model(path, output="joint0", actuator=0, ts=0.01)
        t = spec.tuning(spec.make_plant("joint0", 0.01))
        designs.append((t.order, t.omega_cl, t.k_eso, t.b0))
        pids.append(t.pid_base)
    (n, w, k, b0), (n2, w2, k2, b02) = designs
    assert (n2, w2, k2) == (n, w, k) and b0 > 0 and b02 == pytest.approx(-b0, rel=1e-9)
    # and the mirrored PID: the gains negated (PIDDesign: gains of one sign)
    assert pids[0] is not None and pids[1] is not None and pids[0].kp > 0
    assert (pids[1].kp, pids[1].ki, pids[1].kd) == pytest.approx(
        (-pids[0].kp, -pids[0].ki, -pids[0].kd), rel=1e-9)
