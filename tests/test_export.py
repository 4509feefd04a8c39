"""The C export compiled with the system compiler against the Python controller: bit for bit
in double, bit for bit with the float32 twin in float, error codes for non-finite input and
divergence with the state kept."""

import math
import shutil
import subprocess

import numpy as np
import pytest

from adrc_mj import DivergenceError, TransferFunctionADRC
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.kernel.export import Float32Twin, c_literal, c_sources, to_c

CC = shutil.which("cc")
FLAGS = ["-std=c99", "-pedantic", "-O2", "-ffp-contract=off", "-Wall", "-Werror"]
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this system: the "
                                                 "exported C code is not compiled")

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "ctl.h"

/* stdin: "R y0" (reset) or "S r y rd..." (step), numbers as C strtod reads them (hex floats,
   nan, inf); stdout per step: "rc u" with u printed as a hex double. */
int main(void)
{
    ctl_state st;
    char op, buf[80];
    ctl_init(&st);
    while (scanf(" %c", &op) == 1) {
        TYPE in[2 + CTL_REF_DERIVATIVES];
        TYPE u = 0;
        int i, rc;
        if (op == 'R') {
            if (scanf("%79s", buf) != 1) return 2;
            ctl_reset(&st, (TYPE)strtod(buf, NULL));
            continue;
        }
        for (i = 0; i < 2 + CTL_REF_DERIVATIVES; ++i) {
            if (scanf("%79s", buf) != 1) return 2;
            in[i] = (TYPE)strtod(buf, NULL);
        }
        rc = ctl_step(&st, in[0], in[1], CTL_REF_DERIVATIVES ? in + 2 : NULL, &u);
        printf("%d %a\n", rc, (double)u);
    }
    return 0;
}
"""


def build(design, tmp_path, precision):
    """Export, compile with the driver, return the executable's path."""
    h, c = to_c(design, "ctl", tmp_path, precision=precision)
    (tmp_path / "driver.c").write_text(DRIVER.replace("TYPE", "double" if precision == "double"
                                                      else "float"))
    exe = tmp_path / "driver"
    subprocess.run([CC, *FLAGS, "-o", str(exe), str(c), str(tmp_path / "driver.c"), "-lm"],
                   check=True, capture_output=True, text=True)
    return exe


def run_c(exe, y0, samples):
    """(rc, u) per sample from the compiled controller."""
    lines = [f"R {float.hex(y0)}"] + [
        "S " + " ".join(float.hex(float(v)) for v in (r, y, *rd)) for r, y, rd in samples]
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", check=True,
                         capture_output=True, text=True).stdout.split("\n")
    return [(int(a), float.fromhex(b)) for a, b in (line.split() for line in out if line)]


def run_python(ctrl, y0, samples):
    """(rc, u) per sample from a Python controller: 0 with u, 1 on ValueError, 2 on
    DivergenceError (the state is kept by both)."""
    ctrl.reset(y0)
    out = []
    for r, y, rd in samples:
        try:
            out.append((0, float(ctrl.step(r, y, list(rd)))))
        except DivergenceError:
            out.append((2, math.nan))
        except ValueError:
            out.append((1, math.nan))
    return out


def samples(design, n, seed, dtype=float, bad=False):
    """Reference levels changing every 500 samples, a y that lags them with noise, random
    derivatives; with ``bad``, non-finite r, y, rd and one overflowing y in between."""
    rng = np.random.default_rng(seed)
    levels = np.repeat(rng.uniform(-1.0, 1.0, size=n // 500 + 1), 500)[:n]
    y = np.zeros(n)
    a = math.exp(-1e-3 / 0.3)
    for k in range(1, n):
        y[k] = a * y[k - 1] + (1 - a) * levels[k - 1]
    y += rng.normal(scale=1e-3, size=n)
    rd = rng.normal(scale=0.1, size=(n, design.ref_derivatives))
    cast = (lambda v: np.asarray(v).astype(dtype).astype(float).tolist())
    out = [(r, yy, tuple(d)) for r, yy, d in zip(cast(levels), cast(y), cast(rd))]
    if bad:
        huge = 1e308 if dtype is float else 3e38
        for k, (r, yy, d) in zip(range(1000, n, 997), list(out[1000::997])):
            out[k] = (math.nan, yy, d) if k % 3 == 0 else (r, math.inf, d) if k % 3 == 1 \
                else (r, huge, d)
        if design.ref_derivatives:
            out[1500] = (out[1500][0], out[1500][1], (math.nan,) * design.ref_derivatives)
    return out


def cases(order, labels):
    for label in labels:
        for observer in ("current", "predictive"):
            for form in ("positional", "incremental"):
                yield ADRCDesign.from_label(label, order, 1.5, 10.0, 5.0, 1e-3,
                                            observer=observer, form=form, u_min=-3.0,
                                            u_max=2.5, rate_limit=200.0)


DOUBLE_CASES = [*cases(3, ["oADRC-A", "oADRC-A1", "oADRC-A2", "oADRC-B", "eADRC"]),
                *cases(1, ["oADRC-B"])]
FLOAT_CASES = list(cases(2, ["oADRC-A", "oADRC-B", "eADRC"]))


def _ids(designs):
    return [f"{d.label}-n{d.order}-{d.observer}-{d.form}" for d in designs]


@needs_cc
@pytest.mark.parametrize("design", DOUBLE_CASES, ids=_ids(DOUBLE_CASES))
def test_double_export_equals_python_bitwise(design, tmp_path):
    """10 k samples with both limits active, non-finite inputs and overflows in between: the
    same error codes, and u equal (==, so +0 and -0 count equal) at every other sample."""
    exe = build(design, tmp_path, "double")
    data = samples(design, 10_000, 7, bad=True)
    got, want = run_c(exe, 0.01, data), run_python(design.controller(), 0.01, data)
    assert [rc for rc, _ in got] == [rc for rc, _ in want]
    assert {rc for rc, _ in want} == {0, 1, 2}
    u = np.array([u for rc, u in got if rc == 0])
    assert np.array_equal(u, [u for rc, u in want if rc == 0])
    du = np.abs(np.diff(u))
    assert 0.01 < np.mean(np.isin(u, (-3.0, 2.5))) < 0.99  # magnitude limits active
    assert 0.01 < np.mean(np.isclose(du, 0.2, rtol=1e-9)) < 0.99  # rate limit active


@needs_cc
@pytest.mark.parametrize("design", FLOAT_CASES, ids=_ids(FLOAT_CASES))
def test_float_export_equals_the_float32_twin(design, tmp_path):
    """Float: bit for bit the float32 twin (error codes too), and within 1e-3 of the double
    controller's peak |u| on the same (float-representable) inputs."""
    exe = build(design, tmp_path, "float")
    data = samples(design, 10_000, 11, dtype=np.float32, bad=True)
    got, want = run_c(exe, 0.01, data), run_python(Float32Twin(design), 0.01, data)
    assert [rc for rc, _ in got] == [rc for rc, _ in want]
    assert np.array_equal([u for rc, u in got if rc == 0], [u for rc, u in want if rc == 0])
    clean = samples(design, 10_000, 11, dtype=np.float32)
    u_float = np.array([u for _, u in run_c(exe, 0.01, clean)])
    u_double = np.array([u for _, u in run_python(design.controller(), 0.01, clean)])
    assert np.abs(u_float - u_double).max() <= 1e-3 * np.abs(u_double).max()
    assert np.mean(np.isin(u_double, (-3.0, 2.5))) > 0.02


@needs_cc
def test_export_without_limits_and_no_library_calls(tmp_path):
    """No limits (no clipping code): still bitwise; the object file calls no function at all
    (isfinite is a macro; no allocation)."""
    design = ADRCDesign(2, -2.0, 8.0, 6.0, 1e-3, ref_derivatives=1)
    exe = build(design, tmp_path, "double")
    data = samples(design, 2000, 3)
    assert run_c(exe, 0.2, data) == run_python(design.controller(), 0.2, data)
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm to list the object's undefined symbols")
    obj = tmp_path / "ctl.o"
    subprocess.run([CC, *FLAGS, "-c", "-o", str(obj), str(tmp_path / "ctl.c")], check=True)
    undefined = subprocess.run([nm, "-u", str(obj)], check=True, capture_output=True,
                               text=True).stdout.split()
    assert undefined == []


def test_literals_are_exact_hex_floats():
    for value in (3.0, -0.1, 1e-300, 123456.789, 0.0):
        assert float.fromhex(c_literal(value)) == value
        f = c_literal(value, "float")
        assert f.endswith("f") and float.fromhex(f[:-1]) == float(np.float32(value))
    assert c_literal(3.0) == "0x1.8000000000000p+1"


def test_export_refuses_what_it_cannot_write(tmp_path):
    design = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3)
    with pytest.raises(ValueError, match="transfer-function form"):
        to_c(TransferFunctionADRC.from_design(design), "ctl", tmp_path)
    for name in ("1ctl", "my-ctl", "double", "", None):
        with pytest.raises(ValueError, match="name must be a C identifier"):
            c_sources(design, name)
    with pytest.raises(ValueError, match="precision"):
        c_sources(design, "ctl", precision="half")
    with pytest.raises(ValueError, match="discrete"):
        c_sources(ADRCDesign(2, 1.0, 3.0, 8.0, None), "ctl")
    assert not any(tmp_path.iterdir())  # nothing written, not even a partial file


def test_files_are_written_whole(tmp_path):
    h, c = to_c(ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3), "ctl", tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["ctl.c", "ctl.h"]
    assert "ctl_step" in h.read_text() and '#include "ctl.h"' in c.read_text()


PID_CASES = [PIDDesign(20.0, 200.0, 0.05, 1e-3, 0.01, u_min=-3.0, u_max=2.5),
             PIDDesign(0.0, 3.0, 0.0, 1e-3, 0.02),
             PIDDesign(5.0, 0.0, 0.2, 1e-3, 0.005, u_max=1.0)]


@needs_cc
@pytest.mark.parametrize("design", PID_CASES, ids=["limits", "i-only", "pd-upper"])
@pytest.mark.parametrize("precision", ["double", "float"])
def test_pid_export_equals_python_bitwise(design, precision, tmp_path):
    """The PID's C step (rendered from the statements of the Python PID) against the Python
    PID in double and its float32 twin in float: the same error codes (bad input,
    divergence) and the same u at every other sample, limits active."""
    exe = build(design, tmp_path, precision)
    dtype = float if precision == "double" else np.float32
    data = samples(design, 6000, 5, dtype=dtype, bad=True)
    python = design.controller() if precision == "double" else Float32Twin(design)
    got, want = run_c(exe, 0.01, data), run_python(python, 0.01, data)
    assert [rc for rc, _ in got] == [rc for rc, _ in want]
    assert {rc for rc, _ in want} >= {0, 1}  # divergence too where kp or kd > 0
    assert 2 in {rc for rc, _ in want} or design.kp == design.kd == 0.0
    u = np.array([u for rc, u in got if rc == 0])
    assert np.array_equal(u, [u for rc, u in want if rc == 0])
    if math.isfinite(design.u_max):
        assert 0.01 < np.mean(u == design.u_max) < 0.99
