"""The step kernel: one statement list per controller rendered as the scalar step, the numpy
lanes and C; generated lines visible in tracebacks; compiled code shared per source; bad
step inputs (bools, Decimals, overflowing ints) refused with the parameter's name."""

import math
import traceback
from decimal import Decimal

import numpy as np
import pytest

from adrc_mj import PID, ErrorADRC, OutputADRC, TransferFunctionADRC
from adrc_mj.kernel import codegen
from adrc_mj.batch import BatchADRC, BatchPID
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.plants import LTIPlant


def test_a_traceback_shows_the_generated_lines():
    """The frame of the generated step shows its line: the line of the step's source (as
    generated again here) at the frame's line number, the check of the inputs."""
    ctrl = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3)
    with pytest.raises(ValueError) as info:
        ctrl.step(1.0, math.nan)
    frames = [f for f in traceback.extract_tb(info.tb)
              if f.filename.startswith("<adrc_mj generated")]
    source = codegen.python_source(codegen.step_program(ctrl.design)).splitlines()
    assert frames and frames[0].line == source[frames[0].lineno - 1].strip()
    assert "y - y == 0.0" in frames[0].line and "bad_input" in frames[0].line
    assert frames[0].line in "".join(traceback.format_exception(info.value))


def test_compiled_code_is_shared_per_source_and_per_lane_shape():
    d = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3, u_max=2.0)
    assert d.controller().step.__code__ is d.controller().step.__code__
    assert d.controller().step.__code__ is not d.replace(b0=2.0).controller().step.__code__
    # lanes of one shape with other numbers: one source, one code object
    a = BatchADRC([d, d.replace(b0=2.0, omega_cl=5.0)])
    b = BatchADRC([d.replace(k_eso=4.0), d.replace(b0=-1.0, u_max=7.0)])
    assert a._groups[0].step.__code__ is b._groups[0].step.__code__
    p = BatchPID([1.0, 2.0], [3.0, 4.0], 0.1, 1e-3, derivative_filter_tau=0.01, u_max=2.0)
    q = BatchPID([5.0, 6.0], [7.0, 8.0], 0.2, 1e-3, derivative_filter_tau=0.02, u_max=3.0)
    assert p._lanes.step.__code__ is q._lanes.step.__code__


def test_lanes_of_mixed_structures_and_limits_equal_their_scalar_steps():
    """Lanes of one group mixing oADRC-A/-A1/-B, eADRC, limits and none: each lane equals
    its own scalar controller (the lane source keeps zero coefficients where lanes differ)."""
    base = ADRCDesign(2, 1.5, 6.0, 5.0, 1e-3)
    designs = [base, base.replace(ref_derivatives=1, u_max=0.8), base.replace(
        ref_derivatives=2, rate_limit=30.0), base.replace(structure="error", u_min=-0.5)]
    batch, scalar = BatchADRC(designs), [d.controller() for d in designs]
    assert len(batch._groups) == 1
    rng = np.random.default_rng(0)
    for _ in range(400):
        r, y, rd = rng.normal(size=4), rng.normal(size=4), rng.normal(size=(4, 2))
        u = batch.step(r, y, rd)
        want = [c.step(float(r[i]), float(y[i]), rd[i, : d.ref_derivatives].tolist())
                for i, (c, d) in enumerate(zip(scalar, designs))]
        assert np.array_equal(u, want)


def test_batch_pid_from_designs_equals_the_scalar_pids():
    designs = [PIDDesign(2.0, 8.0, 0.05, 1e-3, 0.01, u_min=-1.0, u_max=1.0),
               PIDDesign(0.5, 0.0, 0.0, 1e-3, 0.02, label="P")]
    batch, scalar = BatchPID.from_designs(designs), [d.controller() for d in designs]
    assert batch.labels == ["PID", "P"]
    rng = np.random.default_rng(1)
    for _ in range(300):
        r, y = rng.normal(size=2), rng.normal(size=2)
        assert np.array_equal(batch.step(r, y), [c.step(float(a), float(b))
                                                 for c, a, b in zip(scalar, r, y)])


STEPPERS = {
    "OutputADRC": lambda: OutputADRC(2, 1.0, 3.0, 8.0, 1e-3),
    "OutputADRC case B": lambda: OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=2),
    "ErrorADRC": lambda: ErrorADRC(2, 1.0, 3.0, 8.0, 1e-3),
    "TransferFunctionADRC": lambda: TransferFunctionADRC.from_design(
        ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)),
    "PID": lambda: PID(1.0, 2.0, 0.1, 1e-3, derivative_filter_tau=0.01),
}
BAD = [(True, 0.0, "r"), (0.0, False, "y"), (np.True_, 0.0, "r"), (2**2000, 0.0, "r"),
       (0.0, -(2**2000), "y"), (Decimal("1"), 0.0, "r"), (0.0, Decimal("0.5"), "y")]


@pytest.mark.parametrize("make", STEPPERS.values(), ids=STEPPERS.keys())
@pytest.mark.parametrize("r, y, name", BAD)
def test_step_refuses_what_is_no_real_number_naming_it(make, r, y, name):
    ctrl = make()
    rd = [0.0] * ctrl.ref_derivatives
    ctrl.step(0.5, 0.1, rd)
    before = np.array(ctrl.state, dtype=float)
    with pytest.raises(ValueError, match=f"^{name} must be a finite number.*got "):
        ctrl.step(r, y, rd)
    assert np.array_equal(np.array(ctrl.state, dtype=float), before)


def test_step_refuses_a_bool_derivative_and_takes_ints_and_numpy_floats():
    ctrl = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=2)
    with pytest.raises(ValueError, match="^rd must hold finite numbers, got"):
        ctrl.step(1.0, 0.0, [True, 0.0])
    twin = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=2)
    assert ctrl.step(1, np.float64(0.25), [np.float32(0.5), 0]) == twin.step(1.0, 0.25,
                                                                            [0.5, 0.0])


@pytest.mark.parametrize("u, d, name", [(True, 0.0, "u"), (0.0, True, "d"),
                                        (2**2000, 0.0, "u"), (Decimal("1"), 0.0, "u")])
def test_lti_plant_step_refuses_what_is_no_real_number_naming_it(u, d, name):
    plant = LTIPlant([1.0], [1.0, 1.0], ts=1e-3)
    plant.reset()
    with pytest.raises(ValueError, match=f"^{name} must be a finite number.*got "):
        plant.step(u, d)


@pytest.mark.parametrize("n_lanes", [-1, 1.5, True, 0, "2"])
def test_batch_pid_refuses_a_bad_lane_count_naming_it(n_lanes):
    """#19 item 22: n_lanes must be an integer >= 1 (bool included in the refusals)."""
    with pytest.raises(ValueError, match=r"^n_lanes must be an integer >= 1, got "):
        BatchPID(1.0, 0.5, 0.0, 1e-3, derivative_filter_tau=0.01, n_lanes=n_lanes)
