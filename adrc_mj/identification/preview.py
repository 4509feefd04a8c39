"""``adrc-mj excite``'s files: the plan, and what its log will look like on the simulated rig."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_plan"]


def write_plan(model: str | os.PathLike[str], out: str | os.PathLike[str], *, seed: int = 0,
               **kwargs: Any) -> list[Path]:
    """Write ``OUT`` (the plan: ``t [s], u [V]``), ``OUT.preview.csv`` (the log the nominal
    simulated rig gives, with the encoders' quantisation and noise of
    :func:`~adrc_mj.identification.bench.bench_log`: a log :func:`adrc_mj.identify` reads)
    and ``OUT.png`` (both), each atomically.

    Parameters
    ----------
    model : str or path-like
        Bundled model name or MJCF file.
    out : str or path-like
        The plan's CSV path.
    seed : int
        Seed of the PRBS and the preview's noise.
    **kwargs
        Passed to :func:`~adrc_mj.identification.plan.excitation`.
    """
    import pandas as pd

    from adrc_mj.core.atomic import atomic_file, check_writable
    from adrc_mj.identification.bench import bench_log, hidden_rig
    from adrc_mj.identification.logs import save_log
    from adrc_mj.identification.plan import excitation

    out = check_writable(out, "--out")
    stem = out.with_suffix("")
    preview_path, png = Path(f"{stem}.preview.csv"), Path(f"{stem}.png")
    plan = excitation(model, seed=seed, **kwargs)
    ts = float(plan.t[1] - plan.t[0])
    log = bench_log(hidden_rig(model, {}), plan.u, ts, seed=seed)
    with atomic_file(out) as tmp:
        pd.DataFrame({"t [s]": plan.t, "u [V]": plan.u}).to_csv(tmp, index=False,
                                                               float_format="%.10g")
    save_log(log, preview_path)
    with atomic_file(png) as tmp:
        _figure(plan, log, tmp)
    return [out, preview_path, png]


def _figure(plan: Any, log: Any, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2 + len(log.outputs), 1, figsize=(12, 3.5 + 2.4 * len(log.outputs)))
    axes[0].plot(plan.t, plan.u, color="k", lw=0.5)
    axes[0].axhline(plan.u_range[0], color="r", lw=0.8, ls=":")
    axes[0].axhline(plan.u_range[1], color="r", lw=0.8, ls=":", label="amplifier range")
    axes[0].set_ylabel("u (V)")
    axes[0].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(plan.describe(), fontsize=8, wrap=True)
    for ax, (name, y) in zip(axes[1:], log.outputs.items()):
        ax.plot(log.t, y, lw=0.7)
        ax.set_ylabel(f"{name} (rad)")
        ax.set_xlabel("t (s)")
        ax.set_title("simulated nominal rig, encoder quantisation and noise (preview)",
                     fontsize=8)
    broad = (plan.t >= plan.rest) & (plan.t < plan.rest + plan.period)
    u = plan.u[broad] - plan.u[broad].mean()
    spectrum = np.abs(np.fft.rfft(u)) ** 2
    f = np.fft.rfftfreq(u.size, plan.t[1] - plan.t[0])
    axes[-1].semilogx(f[1:], 10 * np.log10(spectrum[1:] / spectrum.max() + 1e-12), lw=0.7)
    axes[-1].axvspan(*plan.band, color="tab:green", alpha=0.15, label="stated band")
    axes[-1].set_xlabel("frequency (Hz)")
    axes[-1].set_ylabel("input power (dB)")
    axes[-1].set_title("spectrum of the first broadband segment", fontsize=8)
    axes[-1].set_ylim(-80, 3)
    axes[-1].legend(loc="lower left", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
