"""Every controller and plant of the project satisfies the protocols of adrc_mj.core.protocols:
at run time (``isinstance`` with the runtime-checkable protocols) and for mypy (typed
assignments in a snippet checked by mypy itself, with a wrong one that it must refuse)."""

import math
import pathlib
import textwrap

import numpy as np
import pytest
from mypy import api as mypy_api

from adrc_mj import PID, ErrorADRC, OutputADRC, TransferFunctionADRC, simulate
from adrc_mj.plants import LTIPlant, MujocoPlant
from adrc_mj.core.protocols import Controller, DisturbanceEstimator, LinearPlant, Plant
from adrc_mj.simulation.signals import FilteredStep, Scenario

TS = 1e-3
ROOT = pathlib.Path(__file__).resolve().parents[1]


def controllers():
    return [OutputADRC(2, 1.0, 3.0, 8.0, TS, ref_derivatives=1), ErrorADRC(2, 1.0, 3.0, 8.0, TS),
            TransferFunctionADRC(2, 1.0, 3.0, 8.0, TS, structure="error"),
            PID(1.0, 0.5, 0.1, TS, derivative_filter_tau=0.01)]


def plants():
    return [LTIPlant([1.0], [1.0, 2.0, 1.0], ts=TS, u_max=5.0),
            MujocoPlant("two_mass", output="load_angle", control_dt=TS)]


@pytest.mark.parametrize("ctrl", controllers(), ids=lambda c: type(c).__name__)
def test_controllers_are_controllers(ctrl):
    assert isinstance(ctrl, Controller)
    assert not isinstance(ctrl, Plant)  # no outputs, no linear_model


@pytest.mark.parametrize("plant", plants(), ids=lambda p: type(p).__name__)
def test_plants_are_plants(plant):
    assert isinstance(plant, Plant) and not isinstance(plant, Controller)


def test_every_plant_is_a_linear_plant_and_the_batch_plants_batch_plants():
    """What the analysis and the tuning read (LinearPlant): the LTI plant, a bundled MuJoCo
    model, a rig by joint names, a plant given by its model only; the batch plants are
    BatchPlants (at run time only the members' names are checked: mypy's snippet below checks
    the signatures)."""
    import control

    from adrc_mj.linear.assistant import TransferFunctionPlant
    from adrc_mj.batch import BatchLTIPlant, BatchMujocoPlant, BatchPlant

    rig = MujocoPlant("two_mass", output="load", actuator="motor", control_dt=TS)
    model_only = TransferFunctionPlant(control.tf([2.0], [1.0, 3.0, 0.0]), TS)
    for plant in [*plants(), rig, model_only]:
        assert isinstance(plant, LinearPlant), plant
    assert not isinstance(model_only, Plant)  # no step: it is analysed, never simulated
    assert isinstance(rig, Plant) and rig.rig is not None and rig.layout is None
    # the model-only plant's b0 is the model's high-frequency gain, 2 / 1, an input
    # disturbance's gain the same
    assert (model_only.nominal_b0, model_only.disturbance_gain) == (2.0, 2.0)
    batches = [BatchLTIPlant([LTIPlant([1.0], [1.0, 1.0], ts=TS)]),
               BatchMujocoPlant("two_mass", output="load_angle", n_lanes=2, control_dt=TS)]
    for batch in batches:
        assert isinstance(batch, BatchPlant)


def test_only_the_state_space_adrcs_estimate_f():
    """The ESO-based controllers recover f from their state; the transfer-function form's
    state is filter states, PID has no observer."""
    found = {type(c).__name__: isinstance(c, DisturbanceEstimator) for c in controllers()}
    assert found == {"OutputADRC": True, "ErrorADRC": True, "TransferFunctionADRC": False,
                     "PID": False}


def test_a_plant_without_config_is_no_plant():
    class Bare:
        ts, u_min, u_max = TS, -math.inf, math.inf

        def reset(self):
            return 0.0

        def step(self, u, d=0.0):
            return 0.0

        def outputs(self):
            return {}

        def linear_model(self):
            return None

    assert not isinstance(Bare(), Plant)
    Bare.config = lambda self: {}
    assert isinstance(Bare(), Plant)


def test_plant_configs_are_plain_data_that_rebuild_the_plant():
    """No repr with a memory address in a trajectory: the LTI plant's config holds its
    constructor arguments (a second plant built from them has the same ZOH model)."""
    lti = LTIPlant([2.0, 1.0], [1.0, 3.0, 2.0], delay=0.003, ts=TS, u_min=-1.0)
    config = lti.config()
    assert config.pop("type") == "LTIPlant"
    twin = LTIPlant(**config)
    np.testing.assert_array_equal(twin.Ad, lti.Ad)
    np.testing.assert_array_equal(twin.Bd, lti.Bd)
    assert (twin.delay_samples, twin.u_min, twin.u_max) == (3, -1.0, math.inf)
    traj = simulate(OutputADRC(2, 1.0, 3.0, 8.0, TS), lti, Scenario(FilteredStep(), 0.01))
    assert traj.config["plant"] == lti.config()


SNIPPET = textwrap.dedent('''
    from adrc_mj import PID, ErrorADRC, OutputADRC, TransferFunctionADRC
    from adrc_mj.plants import LTIPlant, MujocoPlant
    from adrc_mj.linear.assistant import TransferFunctionPlant
    from adrc_mj.batch import BatchLTIPlant, BatchPlant
    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.core.protocols import Controller, DisturbanceEstimator, LinearPlant, Plant

    controllers: list[Controller] = [
        OutputADRC(2, 1.0, 3.0, 8.0, 1e-3), ErrorADRC(2, 1.0, 3.0, 8.0, 1e-3),
        TransferFunctionADRC(2, 1.0, 3.0, 8.0, 1e-3),
        PID(1.0, 0.0, 0.0, 1e-3, derivative_filter_tau=0.1)]
    estimators: list[DisturbanceEstimator] = [
        OutputADRC(2, 1.0, 3.0, 8.0, 1e-3), ErrorADRC(2, 1.0, 3.0, 8.0, 1e-3)]
    plants: list[Plant] = [LTIPlant([1.0], [1.0, 1.0], ts=1e-3),
                           MujocoPlant("dc_motor", output="angle")]
    linear: list[LinearPlant] = [
        LTIPlant([1.0], [1.0, 1.0], ts=1e-3), MujocoPlant("dc_motor", output="angle"),
        MujocoPlant("two_mass", output="load", actuator="motor"),
        TransferFunctionPlant(None, 1e-3)]
    batches: list[BatchPlant] = [BatchLTIPlant([LTIPlant([1.0], [1.0, 1.0], ts=1e-3)]),
                                 BatchMujocoPlant("two_mass", output="load_angle", n_lanes=2)]
    wrong: Plant = PID(1.0, 0.0, 0.0, 1e-3, derivative_filter_tau=0.1)  # WRONG
    no_b0: LinearPlant = PID(1.0, 0.0, 0.0, 1e-3, derivative_filter_tau=0.1)  # WRONG
''')


def test_mypy_accepts_every_implementation_and_refuses_a_controller_as_plant(tmp_path,
                                                                             monkeypatch):
    monkeypatch.chdir(ROOT)  # where mypy finds the package's sources
    snippet = tmp_path / "snippet.py"
    snippet.write_text(SNIPPET)
    out, err, status = mypy_api.run([str(snippet), "--follow-imports=silent",
                                     "--cache-dir", str(tmp_path / "cache"),
                                     "--config-file", str(ROOT / "pyproject.toml")])
    wrong = {i + 1 for i, line in enumerate(SNIPPET.splitlines()) if line.endswith("# WRONG")}
    errors = [line for line in out.splitlines() if ": error:" in line]
    flagged = {int(line.split(":")[1]) for line in errors}
    assert flagged == wrong, out + err
    assert status == 1
