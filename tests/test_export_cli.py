"""``adrc-mj export`` writes the C sources of the controller its options name."""

import argparse
import os
import re
import shutil
import subprocess

import pytest

from adrc_mj import export_cli
from adrc_mj.kernel.design import ADRCDesign


def parse(argv):
    parser = argparse.ArgumentParser(prog="adrc-mj")
    export_cli.add_parser(parser.add_subparsers())
    return parser.parse_args(["export", *argv])


def test_export_writes_header_and_source_with_the_designs_gains(tmp_path, capsys):
    args = parse(["--structure", "oADRC-B", "--order", "2", "--b0", "12.5", "--omega-cl",
                  "20", "--k-eso", "4", "--u-min", "-10", "--u-max", "10", "--rate-limit",
                  "500", "--name", "servo", "--out", str(tmp_path)])
    assert args.func(args) == 0
    header, source = (tmp_path / "servo.h").read_text(), (tmp_path / "servo.c").read_text()
    design = ADRCDesign.from_label("oADRC-B", 2, 12.5, 20.0, 4.0, 1e-3, u_min=-10.0,
                                   u_max=10.0, rate_limit=500.0)
    assert "servo_step" in header and "servo_step" in source
    for gain in design.l:  # the observer gains appear as C99 hex-float constants
        assert float.hex(float(gain)) in source or float.hex(float(gain)) in header
    assert "oADRC-B" in capsys.readouterr().out
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc) on this machine: the sources were not compiled")
    cc = subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror",
                         "-c", "servo.c", "-o", "servo.o"], cwd=tmp_path,
                        capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr


def test_export_refuses_bad_parameters_naming_them(tmp_path):
    args = parse(["--order", "2", "--b0", "0", "--omega-cl", "20", "--k-eso", "4",
                  "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="b0"):
        args.func(args)
    assert not any(tmp_path.iterdir())


STUBS = """#include "ctl.h"
double reference_now(void) { return 1.0; }
double encoder_angle(void) { return 0.25; }
void reference_derivatives_now(double *rd)
{
    for (int i = 0; i < CTL_REF_DERIVATIVES; ++i) rd[i] = 0.0;
}
double applied;
void pwm_set(double u) { applied = u; }
"""


@pytest.mark.parametrize("structure", ["eADRC", "oADRC-B"])
def test_readme_interrupt_example_compiles_and_runs(tmp_path, structure):
    """The README's C example, against exported sources, gives the Python controller's u."""
    import re
    from pathlib import Path

    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc) on this machine")
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    (example,) = re.findall(r"```c\n(.*?)```", readme, flags=re.S)
    args = parse(["--structure", structure, "--order", "2", "--b0", "1", "--omega-cl", "3",
                  "--k-eso", "8", "--u-min", "-10", "--u-max", "10", "--name", "ctl",
                  "--out", str(tmp_path)])
    args.func(args)
    main = ('#include <stdio.h>\nint main(void) { control_start(0.25); TIM1_IRQHandler(); '
            'printf("%a %d\\n", applied, ctl_fault); return 0; }\n')
    (tmp_path / "irq.c").write_text(STUBS + example + main)
    cc = subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Werror",
                         "irq.c", "ctl.c", "-o", "irq"], cwd=tmp_path, capture_output=True,
                        text=True)
    assert cc.returncode == 0, cc.stderr
    u_hex, fault = subprocess.run([str(tmp_path / "irq")], capture_output=True, text=True,
                                  check=True).stdout.split()
    ctrl = ADRCDesign.from_label(structure, 2, 1.0, 3.0, 8.0, 1e-3, u_min=-10.0,
                                 u_max=10.0).controller()
    ctrl.reset(0.25)
    rd = (0.0,) * ctrl.ref_derivatives
    assert fault == "0" and float.fromhex(u_hex) == ctrl.step(1.0, 0.25, rd)


# --- issue 19, items 4 and 20 ------------------------------------------------------------------


def export(tmp_path, *extra):
    from adrc_mj import cli

    return cli.main(["export", "--order", "2", "--b0", "1", "--omega-cl", "3", "--k-eso", "8",
                     "--name", "ctl", "--out", str(tmp_path), *extra])


CHATTR = shutil.which("chattr") is not None and hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.mark.skipif(not CHATTR, reason="needs root and chattr (the issue's chattr +i ctl.c)")
def test_a_failed_second_replace_keeps_the_old_pair(tmp_path, capsys):
    """NAME.h and NAME.c were two separate replaces: with ``chattr +i ctl.c`` the second
    failed and an order-3 header sat beside the order-2 source. Now the header written
    first is restored, byte for byte."""
    assert export(tmp_path) == 0
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    subprocess.run(["chattr", "+i", str(tmp_path / "ctl.c")], check=True)
    try:
        if os.access(tmp_path / "ctl.c", os.W_OK) and not _immutable(tmp_path / "ctl.c"):
            pytest.skip("this file system ignores chattr +i")
        capsys.readouterr()
        assert export(tmp_path, "--order", "3") == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"cannot replace {str(tmp_path / 'ctl.c')!r}" in err
        assert "1 file(s) written before it restored" in err
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old
    finally:
        subprocess.run(["chattr", "-i", str(tmp_path / "ctl.c")], check=True)
    assert export(tmp_path, "--order", "3") == 0
    assert b"x[4]" in (tmp_path / "ctl.h").read_bytes()


def _immutable(path):
    out = subprocess.run(["lsattr", str(path)], capture_output=True, text=True).stdout
    return "i" in out.split()[0] if out else False


def test_a_folder_in_the_way_is_refused_before_writing(tmp_path, capsys):
    assert export(tmp_path) == 0
    old_header = (tmp_path / "ctl.h").read_bytes()
    (tmp_path / "ctl.c").unlink()
    (tmp_path / "ctl.c").mkdir()
    assert export(tmp_path, "--order", "3") == 2
    assert "is a directory" in capsys.readouterr().err
    assert (tmp_path / "ctl.h").read_bytes() == old_header


def test_a_failed_second_replace_removes_a_new_first_file(tmp_path, monkeypatch):
    """The pair did not exist: after a failed replace of the source, no header is left."""
    import os

    from adrc_mj.core import atomic
    from adrc_mj.kernel.export import to_c

    calls = []
    real_replace = os.replace

    def replace(src, dst):
        calls.append(dst)
        if str(dst).endswith("ctl.c"):
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(OSError, match="No space left on device"):
        to_c(ADRCDesign(3, 1.0, 3.0, 8.0, 1e-3), "ctl", tmp_path)
    assert [os.path.basename(c) for c in calls] == ["ctl.h", "ctl.c"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name, match", [
    ("ctl\n", "starts with a letter"), ("_math", "leading _ is reserved"),
    ("math", r"shadow <math.h>"), ("Stdio", r"shadow <stdio.h>"), ("while", "keyword"),
    ("c" * 235, "at most 234 characters")])
def test_bad_names_are_refused_naming_why(tmp_path, name, match, capsys):
    from adrc_mj import cli

    assert cli.main(["export", "--order", "2", "--b0", "1", "--omega-cl", "3", "--k-eso",
                     "8", "--name", name, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err) and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_longest_name_is_written_and_compiles(tmp_path):
    """A 234-character name: its temporary NAME.<pid>.partial.h fits 255 bytes."""
    name = "c" * 234
    assert export(tmp_path, "--name", name) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{name}.c", f"{name}.h"]
    if shutil.which("cc"):
        cc = subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-c", f"{name}.c", "-o",
                             "x.o"], cwd=tmp_path, capture_output=True, text=True)
        assert cc.returncode == 0, cc.stderr


def test_out_file_and_huge_order_are_named(tmp_path, capsys):
    (tmp_path / "f").write_text("mine")
    assert export(tmp_path / "f") == 2
    assert f"--out must be a folder, but {str(tmp_path / 'f')!r} is a file" in \
        capsys.readouterr().err
    assert export(tmp_path / "new", "--order", "1000") == 2
    assert "--order must be an integer in 1..10, got 1000" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]
