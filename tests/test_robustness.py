"""adrc-mj robustness: the --quick study end to end, checked against an independent linear
analysis (the paper's discrete ADRC built here from its equations, python-control's
stability_margins), the instability rule on synthetic signals, and bad options."""

from __future__ import annotations

import argparse
import math
import pathlib
import re
import warnings
from types import SimpleNamespace
from typing import Any

import control
import numpy as np
import pandas as pd
import pytest
import scipy.linalg
import scipy.signal

from adrc_mj.studies.robustness import cli
from adrc_mj.studies.robustness import studies as S
from adrc_mj.simulation.metrics import Windows
from adrc_mj.studies.sweep.metrics import StreamingMetrics

TS = 1e-3


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_parser(parser.add_subparsers())
    return parser.parse_args(["robustness", *argv])


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("robustness") / "out"
    args = parse("--out", str(out), "--quick", "--no-progress")
    assert args.func(args) == 0
    return out


# --- an independent linear loop ---------------------------------------------------------------


def adrc_loop(order: int, b0: float, omega: float, k_eso: float) -> control.StateSpace:
    """The feedback path y -> -u of the discrete current-observer ADRC (paper: ESO on the
    integrator chain, ZOH model, observer poles at exp(-k_eso omega ts), law
    u = (k^T 1) xhat / b0 with k from (s + omega)^n), built from the equations."""
    n = order
    A = np.eye(n + 1, k=1)
    B = np.zeros((n + 1, 1))
    B[n - 1] = b0
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, n + 2))]]) * TS)
    Ad, Bd = M[:n + 1, :n + 1], M[:n + 1, n + 1:]
    c = np.eye(1, n + 1)
    poles = [math.exp(-k_eso * omega * TS)] * (n + 1)
    l = np.asarray(control.acker(Ad.T, (c @ Ad).T, poles)).reshape(-1, 1)
    k = [math.comb(n, j) * omega ** (n - j) for j in range(n)]  # (s + omega)^n
    g = np.array([[*k, 1.0]]) / b0
    I = np.eye(n + 1)
    return control.ss((Ad - Bd @ g) @ (I - l @ c), (Ad - Bd @ g) @ l, g @ (I - l @ c),
                      g @ l, TS)


def gp2_gain_margins(omega: float) -> np.ndarray:
    """Every gain margin of the GP2 loop at omega_cl (paper's k_eso = 8, b0 = 1), by
    python-control's stability_margins."""
    plant = control.c2d(control.ss(control.tf([1.0], [1.0, 2.0, 1.0])), TS, "zoh")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its note that it falls back to the 'frd' method
        gm = control.stability_margins(adrc_loop(2, 1.0, omega, 8.0) * plant,
                                       returnall=True)[0]
    return np.sort(np.atleast_1d(gm))


# --- the quick study ----------------------------------------------------------------------------


def test_quick_outputs_exist_and_are_complete(quick: pathlib.Path) -> None:
    from adrc_mj.io.recording import load

    table = pd.read_parquet(quick / "results.parquet")
    assert set(table["study"]) == {"b0", "mc"} and set(table["plant"]) == set(S.PLANTS)
    assert set(table["controller.structure"]) == set(S.STRUCTURES)
    pngs = sorted(p.name for p in (quick / "figures").glob("*.png"))
    assert pngs == sorted([f"maps_{p}.png" for p in S.PLANTS]
                          + [f"{k}_{p}.png" for k in ("box", "tornado") for p in S.MUJOCO_PLANTS])
    for name in pngs:
        assert (quick / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    runs = load(quick / "worst.rrd")
    labels = [r.label for r in runs]
    assert len(labels) >= 2 * len(S.STRUCTURES)
    for label in labels:  # each recorded run is the table's worst stable or first bad draw
        plant, structure, _, run = label.split()[:4]
        study = table[table["study"] == ("b0" if "b0 map" in label else "mc")]
        g = study[(study["plant"] == plant) & (study["controller.structure"] == structure)]
        if "highest IAE" in label:
            assert int(run) == g.loc[g[g["status"] == "ok"]["iae"].idxmax(), "run"]
        else:
            assert int(run) == g[g["status"] != "ok"]["run"].min()
            assert label.endswith(f"{g.set_index('run').loc[int(run), 'status']})")
    b0 = table[table["study"] == "b0"]
    failing = b0[b0["status"] != "ok"].groupby(["plant", "controller.structure"]).size()
    assert sum("b0 map" in label for label in labels) == len(failing) > 0  # failures recorded
    import rerun as rr

    entities = {c.entity_path for c in rr.chunk.RrdReader(quick / "worst.rrd").stream()}
    for i, label in enumerate(labels):  # a 3-D rig for the MuJoCo plants' runs only
        root = f"/runs/{rr.escape_entity_path_part(f'{i:02d}_{label}')}"
        rig = any(e.startswith(f"{root}/bodies/") for e in entities)
        assert rig == (label.split()[0] in S.MUJOCO_PLANTS), label
    assert not list(quick.rglob("*.partial*"))


def test_gp2_margin_boundary_equals_an_independent_loop(quick: pathlib.Path) -> None:
    """The margin interval of every GP2 ADRC loop equals the gain margins python-control
    finds on the loop built here, and the simulated boundary brackets it within one step."""
    table = pd.read_parquet(quick / "results.parquet")
    gp2 = table[(table["study"] == "b0") & (table["plant"] == "GP2")
                & (table["controller.structure"] != "PID")]
    checked = 0
    for (structure, omega), g in gp2.groupby(["controller.structure", "controller.omega_cl"]):
        gm = gp2_gain_margins(float(omega))
        lo = gm[gm < 1].max() if (gm < 1).any() else 0.0
        hi = gm[gm > 1].min()
        assert g["margin_high"].iloc[0] == pytest.approx(hi, rel=1e-5), (structure, omega)
        assert g["margin_low"].iloc[0] == pytest.approx(lo, rel=1e-5, abs=1e-12)
        ratios = g["plant.gain_ratio"].to_numpy()
        step = ratios[1] / ratios[0]
        ok = g[g["status"] == "ok"]["plant.gain_ratio"]
        # stable grid points inside the independent interval, none more than a step outside
        assert ok.between(lo / step, hi * step).all()
        inside = ratios[(ratios > lo * step) & (ratios < hi / step)]
        assert set(inside) <= set(ok), (structure, omega)
        checked += 1
    assert checked == 9


def test_summary_claims_give_the_independent_interval(quick: pathlib.Path) -> None:
    text = (quick / "summary.md").read_text()
    hi = gp2_gain_margins(3.0)
    hi = hi[hi > 1].min()
    ratios = np.array(S.ratio_grid(True))
    last_stable = ratios[ratios < hi].max()
    for structure in ("oADRC-B", "eADRC"):
        m = re.search(rf"- {structure} stays stable for b/b0 in \[([\d.]+), ([\d.]+)\] at "
                      rf"omega_cl = 3 rad/s", text.split("### GP2")[1])
        assert m, structure
        assert float(m.group(1)) == pytest.approx(0.1, rel=1e-3)
        assert float(m.group(2)) == pytest.approx(last_stable, rel=2e-3)
    assert "unstable* if" in text and "log-uniform" in text


def test_linear_stability_is_the_same_for_every_adrc_structure(quick: pathlib.Path) -> None:
    """G_FB does not depend on the structure: the eigenvalue verdicts agree on every plant
    (and, on GP2, with the independent loop's closed-loop poles)."""
    table = pd.read_parquet(quick / "results.parquet")
    b0 = table[(table["study"] == "b0") & (table["controller.structure"] != "PID")]
    verdicts = b0.pivot_table(index=["plant", "controller.omega_cl", "plant.gain_ratio"],
                              columns="controller.structure", values="linear_stable")
    assert (verdicts.nunique(axis=1) == 1).all()
    plant = control.c2d(control.ss(control.tf([1.0], [1.0, 2.0, 1.0])), TS, "zoh")
    for (name, omega, ratio), row in verdicts.loc[["GP2"]].iterrows():
        closed = control.feedback(ratio * adrc_loop(2, 1.0, omega, 8.0) * plant, 1)
        stable = bool(np.all(np.abs(np.linalg.eigvals(closed.A)) < 1))
        assert bool(row.iloc[0]) == stable, (omega, ratio)


def test_monte_carlo_draws_lie_in_the_stated_ranges_and_are_paired(quick: pathlib.Path) -> None:
    table = pd.read_parquet(quick / "results.parquet")
    mc = table[table["study"] == "mc"]
    for name, (low, high) in S.UNCERTAINTY.items():
        column = f"draw.{name.partition('.')[2]}"
        values = mc[column].dropna()
        assert values.between(low, high).all() and len(values) > 0
    assert mc["draw.encoder_counts"].between(1024, 65536).all()
    assert mc["draw.noise_std"].between(*S.NOISE_FACTOR).all()
    for _, g in mc.groupby("plant"):  # every structure meets the same draws and seeds
        cols = ["run", "draw.load_inertia", "draw.friction", "scenario.seed"]
        frames = [h[cols].reset_index(drop=True) for _, h in g.groupby("controller.structure")]
        for f in frames[1:]:
            pd.testing.assert_frame_equal(frames[0], f)


def gp2_zoh() -> control.StateSpace:
    """GP2 = 1/(s+1)^2 as x' = A x + B u, y = x1, sampled with a zero-order hold (matrix
    exponential of the augmented system)."""
    A, B = np.array([[0.0, 1.0], [-1.0, -2.0]]), np.array([[0.0], [1.0]])
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 3))]]) * TS)
    return control.ss(M[:2, :2], M[:2, 2:], [[1.0, 0.0]], 0.0, TS)


def independent_growth(omega: float, ratio: float) -> float:
    """max ln|z| / ts of the GP2 ADRC loop (k_eso 8, b0 1) built here, the plant input times
    ``ratio``."""
    closed = control.feedback(ratio * gp2_zoh() * adrc_loop(2, 1.0, omega, 8.0), 1)
    return float(np.log(np.abs(np.linalg.eigvals(closed.A)).max()) / TS)


def test_growth_rates_equal_an_independent_loop_and_decide_the_verdict(
        quick: pathlib.Path) -> None:
    """The issue's miss: GP2, oADRC-A, omega_cl 1.5, b/b0 = 10 grows at 2.06 /s although its
    tail shows no growth (1.34 < 2); it is unstable now. Every GP2 ADRC row's growth rate is
    the independent loop's, and every unstable one is not ok."""
    table = pd.read_parquet(quick / "results.parquet")
    gp2 = table[(table["study"] == "b0") & (table["plant"] == "GP2")
                & (table["controller.structure"] != "PID")]
    case = gp2[(gp2["controller.structure"] == "oADRC-A") & (gp2["controller.omega_cl"] == 1.5)
               & np.isclose(gp2["plant.gain_ratio"], 10.0)].iloc[0]
    assert independent_growth(1.5, 10.0) == pytest.approx(2.06, abs=0.005)  # the issue's
    assert case["tail_growth"] < 2 and case["status"] == "unstable"
    for _, row in gp2.iterrows():
        want = independent_growth(row["controller.omega_cl"], row["plant.gain_ratio"])
        assert row["linear_growth"] == pytest.approx(want, rel=1e-6, abs=1e-6)
        if want > 1e-3:
            assert row["status"] != "ok", row


def test_summary_lists_every_disagreement(quick: pathlib.Path) -> None:
    """The summary's table has one row per run whose simulated verdict (diverged, or the tail
    rule recomputed here from the tail columns) differs from the linear one."""
    table = pd.read_parquet(quick / "results.parquet")
    with np.errstate(invalid="ignore"):
        tail = (((table["tail_growth"] > 2) & (table["tail_excess"] > 1))
                | (table["tail_saturation"] >= 0.05))
    simulated = (table["status"] == "diverged") | tail
    differ = table[simulated != (table["linear_growth"] > 1e-3)]
    text = (quick / "summary.md").read_text()
    section = text.split("Every disagreement")[1].split("\n\n")[1]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line
            and not line.startswith("| plant")]
    assert len(rows) == len(differ) >= 1
    assert "| GP2 | oADRC-A | b0: omega_cl 1.5, b/b0 10 | +2.06 |" in section
    assert "within one grid step" not in text


# --- the instability rule ------------------------------------------------------------------------


def _blocks(t: np.ndarray, e: np.ndarray, u: np.ndarray, size: int = 100) -> list[Any]:
    return [SimpleNamespace(k0=k, t=t[k:k + size], r=e[:, k:k + size],
                            y=np.zeros_like(e[:, k:k + size]), u=u[:, k:k + size])
            for k in range(0, t.size, size)]


def test_rule_and_tail_metrics_on_synthetic_signals() -> None:
    """Lanes: a decaying transient with noise (ok), a growing oscillation (unstable), an
    oscillation between the limits (unstable), u held at one limit (ok). u_tail_std against
    numpy's least-squares line."""
    t = np.arange(3001) * TS
    rng = np.random.default_rng(1)
    noise = 0.01 * rng.standard_normal(t.size)
    e = np.stack([np.exp(-3 * t) + noise, 0.01 * np.exp(2.5 * t) * np.sin(40 * t),
                  np.sin(40 * t), 0.1 + noise])
    u = np.stack([2 + t + noise, e[1], np.clip(5 * np.sin(40 * t), -1, 1),
                  np.ones_like(t)])
    w = Windows((0.0, 1.5), 1.5, 2.25, (2.25, 3.0))
    end = StreamingMetrics.window_end(w, TS, t.size)
    acc = StreamingMetrics([w] * 4, list(e[:, end]), TS, t.size,
                           u_limits=(np.full(4, -1.0), np.full(4, 1.0)))
    for block in _blocks(t, e, u):
        acc.update(block)
    status = acc.status(["ok"] * 4)
    assert list(status) == ["ok", "unstable", "unstable", "ok"]
    # a growing linear loop is unstable whatever the tail; a diverged lane stays diverged
    status = acc.status(["ok", "ok", "diverged", "ok"], [0.5, -1.0, 3.0, math.nan])
    assert list(status) == ["unstable", "unstable", "diverged", "ok"]
    got = acc.result(["ok"] * 4)
    tail = (t >= 2.25 - 1e-9)
    for i in range(4):  # the definition by other routines (linear detrend, sosfilt)
        d = scipy.signal.detrend(u[i, tail])
        sos = scipy.signal.butter(2, 1.0, btype="highpass", fs=1 / TS, output="sos")
        want = np.std(scipy.signal.sosfilt(sos, d - d[0]))
        assert got["u_tail_std"][i] == pytest.approx(want, rel=1e-7, abs=1e-12)
    mid = 2.625
    first, second = tail & (t < mid), t >= mid
    want = np.abs(e[1, second]).max() / np.abs(e[1, first]).max()
    assert got["tail_growth"][1] == pytest.approx(want, rel=1e-12)
    assert got["u_tail_std"][0] == pytest.approx(0.01, rel=0.15)


# --- statistics ---------------------------------------------------------------------------------


def test_spearman_p_values_are_those_of_a_permutation_test() -> None:
    """Against scipy.stats.permutation_test on the ranks (every pairing up to n = 9; at
    n = 15 within the Monte Carlo error of two seeded 99999-pairing tests) and
    scipy.stats.spearmanr from n = 30; inf values tie at the worst rank."""
    from scipy import stats

    from adrc_mj.studies.robustness.tables import spearman

    rng = np.random.default_rng(7)
    for n in (5, 7, 15, 40):
        x = rng.random(n)
        y = x + rng.random(n)
        y[:2] = math.inf
        ry = stats.rankdata(y)
        rho, p, method = spearman(x, y)
        if n == 40:
            want = stats.spearmanr(x, ry)
            assert (rho, method) == (pytest.approx(want.statistic), "asymptotic")
            assert p == pytest.approx(want.pvalue, rel=1e-12)
            continue
        ref = stats.permutation_test(
            (stats.rankdata(x),), lambda a: stats.pearsonr(a, ry).statistic,
            permutation_type="pairings", n_resamples=math.inf if n <= 9 else 99_999, rng=1)
        assert rho == pytest.approx(ref.statistic, rel=1e-12)
        if n <= 9:
            assert method == "exact" and p == pytest.approx(ref.pvalue, rel=1e-12)
        else:
            assert method == "permutation" and p == pytest.approx(ref.pvalue, abs=4e-3)


def test_sensitivities_rank_censored_draws_worst_and_drop_none(quick: pathlib.Path) -> None:
    """Every Monte Carlo draw enters each correlation (n = draws); a draw that is not ok or
    never recovered is censored, counted, and ties at the worst rank."""
    from adrc_mj.studies.robustness.tables import sensitivities

    table = pd.read_parquet(quick / "results.parquet")
    rho = sensitivities(table)
    assert set(rho["n"]) == {6}
    mc = table[table["study"] == "mc"]
    for _, r in rho[rho["metric"] == "disturbance_recovery_s"].iterrows():
        g = mc[(mc["plant"] == r["plant"]) & (mc["controller.structure"] == r["structure"])]
        censored = (g["status"] != "ok") | np.isinf(g["disturbance_recovery_s"])
        assert r["censored"] == int(censored.sum())
        if np.isfinite(r["rho"]):
            assert r["method"] == "exact" and r["p"] >= 2 / math.factorial(6) - 1e-15
    assert rho.loc[rho["censored"] > 0, "n"].eq(6).all() and (rho["censored"] > 0).any()


# --- options ------------------------------------------------------------------------------------


def test_bad_options_are_refused_before_any_run(tmp_path: pathlib.Path) -> None:
    from adrc_mj.studies.robustness.run import run_robustness

    with pytest.raises(ValueError, match=r"draws must be an integer in 1..10000000, got 0"):
        run_robustness(tmp_path / "a", draws=0)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("keep")
    with pytest.raises(ValueError, match="did not write"):
        run_robustness(foreign, quick=True)
    assert sorted(p.name for p in foreign.iterdir()) == ["mine.txt"]
    assert not (tmp_path / "a").exists()


def test_figures_mark_the_nominal_point_and_carry_units_and_n(quick: pathlib.Path,
                                                              monkeypatch, tmp_path) -> None:
    """The maps mark b / b0 = 1 at the given nominal omega_cl and name the IAE's unit on the
    colour bar; each box is labelled with its n, the finite values of the stable draws
    counted here from the table (status ok)."""
    from adrc_mj.studies.robustness import figures

    table = pd.read_parquet(quick / "results.parquet")
    figs: dict[str, Any] = {}

    def keep(fig: Any, path: pathlib.Path) -> pathlib.Path:
        figs[path.stem] = fig
        return path

    monkeypatch.setattr(figures, "_save", keep)
    figures.write_figures(table, tmp_path, {"two_mass": 6.0})
    maps = figs["maps_two_mass"]
    marks = [line for ax in maps.axes for line in ax.get_lines() if line.get_marker() == "*"]
    assert marks and all(list(m.get_xdata()) == [1.0] and list(m.get_ydata()) == [6.0]
                         for m in marks)
    assert any(ax.get_ylabel() == "IAE of the step (rad s); grey: not stable"
               for ax in maps.axes)
    assert not [line for ax in figs["maps_GP2"].axes for line in ax.get_lines()
                if line.get_marker() == "*"]  # no nominal given: none drawn
    box = figs["box_two_mass"]
    mc = table[(table["study"] == "mc") & (table["plant"] == "two_mass")]
    censored = 0
    for ax in box.axes:  # n drawn, and the stable draws' inf (e.g. never recovered) counted
        metric = next(m for m in figures.PERFORMANCE
                      if ax.get_title().split("\n")[0] == figures.metric_label(m, "two_mass"))
        for tick in ax.get_xticklabels():
            structure, n = tick.get_text().split("\nn = ")
            n, _, inf = n.partition(", +")
            values = mc[(mc["controller.structure"] == structure)
                        & (mc["status"] == "ok")][metric].to_numpy(float)
            assert int(n) == np.isfinite(values).sum()
            assert (int(inf.removesuffix(" inf")) if inf else 0) == np.isposinf(values).sum()
            censored += np.isposinf(values).sum()
        assert ("counted, not drawn" in ax.get_title()) == any(
            ", +" in t.get_text() for t in ax.get_xticklabels())
    assert censored > 0  # the quick study's two-mass loads are not all recovered
    assert box.axes[0].get_title().endswith("(rad s)")
