"""C export for a board: write an eADRC as C99 (`ctl.h`, `ctl.c`), compile it with the
system's C compiler next to a small test driver, run it on a recorded measurement and check
that the compiled controller gives the Python controller's u bit for bit.

    python examples/c_export.py [OUT_DIR]

On the board, call ctl_reset once and ctl_step from the control interrupt (see the README's
1 kHz interrupt example).
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from adrc_mj import ErrorADRC
from adrc_mj.kernel.export import to_c

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/c_export")
cc = shutil.which("cc") or sys.exit("needs a C compiler on the PATH (cc)")

# the controller: eADRC of order 2 at 1 kHz, +-10 V, at most 1000 V/s
ctrl = ErrorADRC(2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=1e-3, u_min=-10.0, u_max=10.0,
                 rate_limit=1000.0)
to_c(ctrl, "ctl", out, precision="double")

# a "recorded" measurement: a noisy step response, and the reference
rng = np.random.default_rng(0)
k = np.arange(2000)
y = 1.0 - np.exp(-k * 1e-3 * 2.0) + 1e-3 * rng.standard_normal(k.size)
r = np.ones_like(y)
np.savetxt(out / "ry.txt", np.column_stack([r, y]), fmt="%.17g")

# the driver: read r, y per line, print u with all its digits (%a: exact hex float)
(out / "main.c").write_text("""\
#include <stdio.h>
#include "ctl.h"

int main(void)
{
    ctl_state s;
    double r, y, u;
    ctl_reset(&s, 0.0);
    while (scanf("%lf %lf", &r, &y) == 2) {
        if (ctl_step(&s, r, y, NULL, &u) != CTL_OK)
            return 1;
        printf("%a\\n", u);
    }
    return 0;
}
""")
# as the export promises: without fast-math and with -ffp-contract=off
subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-o", str(out / "ctl_test"),
                str(out / "main.c"), str(out / "ctl.c"), "-lm"], check=True)
run = subprocess.run([str(out / "ctl_test")], input=(out / "ry.txt").read_text(),
                     capture_output=True, text=True, check=True)
u_c = np.array([float.fromhex(line) for line in run.stdout.split()])

ctrl.reset(0.0)
u_py = np.array([ctrl.step(ri, yi) for ri, yi in zip(r, y)])
print(f"{u_c.size} samples; largest |u| {np.max(np.abs(u_c)):.3f} V; "
      f"C equals Python bit for bit: {np.array_equal(u_c, u_py)}")
