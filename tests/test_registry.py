"""The model registry: one spec per model, read by compare, envs, policies and scripts."""

import math

import gymnasium as gym
import pytest

import adrc_mj.envs  # noqa: F401  (registers the env ids)
from adrc_mj.studies import registry
from adrc_mj.plants import LTIPlant, MujocoPlant, paper_plant
from adrc_mj.plants.mujoco_plant import BUNDLED_MODELS


def test_the_registry_covers_the_papers_plants_and_the_mujoco_models():
    assert set(registry.MODELS) == {"GP1", "GP2", "GP3", "dc_motor", "two_mass",
                                    "two_mass_vertical"}
    assert {n for n, s in registry.MODELS.items() if s.is_mujoco} == set(BUNDLED_MODELS)


@pytest.mark.parametrize("name, omega_cl, k_eso", [
    ("GP1", 3.0, 8.0),  # paper, Figs. 6-8: "fixed tuning parameters omega_CL = 3 rad/s, k_ESO = 8"
    ("GP2", 3.0, 8.0),
    ("GP3", 2.5, 5.0),  # paper, Fig. 11: "the same omega_CL = 2.5 rad/s and k_ESO = 5"
])
def test_the_paper_plants_carry_the_papers_tuning(name, omega_cl, k_eso):
    order = {"GP1": 1, "GP2": 2, "GP3": 3}[name]  # degrees of the paper's denominators
    tuning = registry.default_tuning(name)
    assert (tuning.order, tuning.omega_cl, tuning.k_eso, tuning.b0) == (order, omega_cl, k_eso,
                                                                       1.0)
    assert tuning.ts == 1e-3 and tuning.pid_base is None
    # a plant with the paper's transfer function gets the same rule, whatever its ts
    assert registry.default_tuning(paper_plant(name, 0.01)).omega_cl == omega_cl
    ctrl = tuning.adrc("eADRC")
    assert (ctrl.order, ctrl.omega_cl, ctrl.k_eso) == (order, omega_cl, k_eso)
    with pytest.raises(ValueError, match="PID"):
        tuning.pid()


def test_paper_plants_are_the_papers_transfer_functions():
    """eqn:first_order_plant e^{-0.2 s}/(s+1), eqn:second_order_plant 1/(s+1)^2,
    eqn:Third_order_plant_model 1/(s^3 + s^2 + s + 1)."""
    expected = {"GP1": ((1.0,), (1.0, 1.0), 0.2), "GP2": ((1.0,), (1.0, 2.0, 1.0), 0.0),
                "GP3": ((1.0,), (1.0, 1.0, 1.0, 1.0), 0.0)}
    for name, (num, den, delay) in expected.items():
        plant = registry.MODELS[name].make_plant(ts=0.01)
        assert isinstance(plant, LTIPlant) and (plant.num, plant.den, plant.delay) == (
            num, den, delay)
        assert registry.MODELS[name].describes(plant)
    # another transfer function is none of them: the generic rule, not a paper tuning
    other = LTIPlant((1.0,), (1.0, 3.0, 2.0), ts=1e-3)
    assert not any(spec.describes(other) for spec in registry.MODELS.values())


@pytest.mark.parametrize("name", sorted(BUNDLED_MODELS))
def test_mujoco_specs_match_the_plants_layout_and_file(name):
    spec = registry.MODELS[name]
    assert spec.outputs == BUNDLED_MODELS[name].outputs  # the plant's own layout table
    assert spec.default_output == spec.outputs[0] and spec.path().is_file()
    assert spec.path().name == f"{name}.xml"
    plant = spec.make_plant()
    assert plant.config()["model"] == name and plant.output == spec.default_output
    assert plant.ts == 1e-3
    # the env registered on the model runs it, with the same tuning
    env = gym.make(spec.env_id)
    assert gym.spec(spec.env_id).kwargs == {"model": name}
    assert env.unwrapped.plant.config()["model"] == name
    assert registry.default_tuning(spec.env_id) == registry.default_tuning(env)
    env.close()


def test_a_copy_of_a_bundled_file_gets_the_same_designed_tuning(tmp_path):
    spec = registry.MODELS["two_mass"]
    copy = tmp_path / "mine.xml"
    copy.write_text(spec.path().read_text())
    own = registry.default_tuning(MujocoPlant(copy, output="load_angle"))
    assert own == registry.default_tuning("two_mass")
    assert own.rule.startswith("tuning assistant (phase margin >= 45 deg, gain margin >= 6 dB")
    assert own.report is not None and own.report.order == own.order


def test_nominal_tunings_are_the_assistants_design_for_the_stated_targets():
    """Each MuJoCo model's nominal tuning is tune() with DESIGN_TARGETS and the encoder; its
    PID gains stay those of the bandwidth rule."""
    from adrc_mj.linear import assistant

    for name in ("two_mass", "dc_motor"):
        plant = registry.MODELS[name].make_plant()
        tuning = registry.default_tuning(name)
        report = assistant.tune(plant, targets=registry.DESIGN_TARGETS, sensor=assistant.ENCODER)
        assert (tuning.order, tuning.omega_cl, tuning.k_eso, tuning.b0) == (
            report.order, report.omega_cl, report.k_eso, report.b0)
        old = registry.BandwidthRule()(plant)
        assert tuning.pid_base == old.pid_base


def test_bad_names_outputs_and_orders_are_refused():
    with pytest.raises(ValueError, match="plant must be one of .*got 'GP4'"):
        registry.model("GP4")
    with pytest.raises(ValueError, match="output must be one of \\['y'\\] for model 'GP2'"):
        registry.MODELS["GP2"].make_plant("x")
    with pytest.raises(ValueError, match="xml_file needs a MuJoCo model"):
        registry.MODELS["GP2"].make_plant(xml_file="x.xml")
    with pytest.raises(ValueError, match="order must be an integer >= 1, got 0"):
        registry.default_tuning("GP3", order=0)
    with pytest.raises(ValueError, match="order must be an integer in 1..4, got 5"):
        registry.default_tuning("dc_motor", order=5)
    with pytest.raises(ValueError, match="binding constraint .*; best tuning found: order 4"):
        registry.default_tuning("two_mass", order=4)  # its u noise or phase margin
    with pytest.raises(ValueError, match="has no MJCF file"):
        registry.MODELS["GP1"].path()


def test_scenario_spec_checks_its_event_times():
    base = registry.MODELS["GP2"].scenario
    assert base.duration == 20.0 and base.step_tau == 0.2  # the paper's Fig. 8 setting
    with pytest.raises(ValueError, match="load_times must lie in \\[0, duration = 5"):
        registry.ScenarioSpec(**{**vars(base), "duration": 5.0})
    with pytest.raises(ValueError, match="step_times must hold at least one"):
        registry.ScenarioSpec(**{**vars(base), "step_times": (), "step_levels": ()})
    with pytest.raises(ValueError, match="duration must be a finite number > 0"):
        registry.ScenarioSpec(**{**vars(base), "duration": math.inf})
