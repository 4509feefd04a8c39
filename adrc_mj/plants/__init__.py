"""Plants: LTI transfer functions with dead time (the paper's test plants) and MuJoCo models."""

from adrc_mj.plants.lti import PAPER_PLANTS, LTIPlant, paper_plant
from adrc_mj.plants.mujoco_plant import BUNDLED_MODELS, MujocoPlant

__all__ = ["LTIPlant", "PAPER_PLANTS", "paper_plant", "MujocoPlant", "BUNDLED_MODELS"]
