"""adrc-mj: linear ADRC in output and error form on LTI and MuJoCo plants.

Follows Madonski, Herbst, Stankovic, "ADRC in Output and Error Form: Connection,
Equivalence, Performance", Control Theory and Technology, 2023.

Importing the package registers the gymnasium envs ``adrc_mj/DCMotor-v0``,
``adrc_mj/TwoMass-v0`` and ``adrc_mj/TwoMassVertical-v0`` and nothing else: the names below
(and the submodules) are imported on first use (PEP 562), so ``import adrc_mj`` loads neither
python-control, scipy.signal, MuJoCo, rerun nor matplotlib.

The modules are grouped into packages by concept, on floors (a package imports only lower
ones), bottom to top: ``core``, ``kernel``, ``simulation``, ``linear``, ``plants``, ``batch``,
``agents``, ``io``, ``identification``, ``studies``, ``envs`` and the command line ``cli``
(README.md, Layout, has each package's modules).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

import adrc_mj.envs  # noqa: F401  (registration only; imports gymnasium, not mujoco)
# the function simulate, bound here once (numpy only); its module is adrc_mj.simulation.simulate
from adrc_mj.simulation.simulate import Trajectory, simulate

if TYPE_CHECKING:  # what __getattr__ returns, for type checkers
    __version__: str
    from adrc_mj.agents import policies
    from adrc_mj.agents.policies import run_episode
    from adrc_mj.batch import BatchTrajectory, simulate_batch
    from adrc_mj.core.errors import DivergenceError
    from adrc_mj.identification.fit import identify
    from adrc_mj.kernel import tuning
    from adrc_mj.kernel.controllers import PID, ErrorADRC, OutputADRC
    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.linear import analysis, assistant, transfer
    from adrc_mj.linear.assistant import TuningReport, tune
    from adrc_mj.linear.tf_controller import TransferFunctionADRC
    from adrc_mj.linear.transfer import transfer_functions
    from adrc_mj.simulation import metrics, signals

#: Public name -> module that defines it.
_ATTRIBUTES = {
    "ADRCDesign": "adrc_mj.kernel.design", "DivergenceError": "adrc_mj.core.errors",
    "OutputADRC": "adrc_mj.kernel.controllers", "ErrorADRC": "adrc_mj.kernel.controllers",
    "PID": "adrc_mj.kernel.controllers", "TransferFunctionADRC": "adrc_mj.linear.tf_controller",
    "simulate_batch": "adrc_mj.batch", "BatchTrajectory": "adrc_mj.batch",
    "run_episode": "adrc_mj.agents.policies", "transfer_functions": "adrc_mj.linear.transfer",
    "tune": "adrc_mj.linear.assistant", "TuningReport": "adrc_mj.linear.assistant",
    "identify": "adrc_mj.identification.fit",
}
#: Submodules reachable as attributes of the package -> their module.
_SUBMODULES = {
    "analysis": "adrc_mj.linear.analysis", "assistant": "adrc_mj.linear.assistant",
    "metrics": "adrc_mj.simulation.metrics", "policies": "adrc_mj.agents.policies",
    "signals": "adrc_mj.simulation.signals", "transfer": "adrc_mj.linear.transfer",
    "tuning": "adrc_mj.kernel.tuning",
}

__all__ = ["Trajectory", "simulate", "__version__", *_ATTRIBUTES, *_SUBMODULES]


def __getattr__(name: str) -> Any:
    """A public name or submodule, imported on first access; ``__version__`` from the
    installed package's metadata."""
    if name == "__version__":
        from adrc_mj.io.cliformat import package_version

        value: Any = package_version()
    elif name in _ATTRIBUTES:
        value = getattr(importlib.import_module(_ATTRIBUTES[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(_SUBMODULES[name])
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
