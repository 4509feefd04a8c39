"""The one generator of every controller step: statement lists rendered as Python, numpy or C.

A step is a short list of straight-line statements (:class:`Program`): :func:`adrc_program`
builds the discrete ADRC's (every observer form, structure, number of reference
derivatives, form and limit), :func:`pid_program` the PID's. Each is rendered three ways
from the same statements:

- :func:`python_source`: the scalar step, gains folded in as exact float literals
  (:mod:`adrc_mj.kernel.controllers` executes it; with ``cast`` the float32 twin);
- :func:`lanes_source`: the step of N lanes on numpy arrays (:mod:`adrc_mj.batch`), one
  number per lane bound as a name, so the source (and its compiled code) depends only on the
  shape of the lanes and is shared by all batches of that shape;
- :func:`adrc_mj.kernel.export.c_sources`: C99.

The expressions are the same text in all three (``+``, ``-``, ``*``, ``/``, comparisons
and parentheses, left to right), so with ``-ffp-contract=off`` the C step computes what the
Python step computes, operation by operation, and a lane computes what the scalar step of
its design computes. Lanes of one group may differ in structure, reference derivatives and
limits: a term whose coefficient is 0 in some lanes is kept with that 0 (``0.0 * x`` is
``+-0.0``, which leaves a finite sum unchanged), ``1.0 * x == x``, and a limit of +-inf
clips nothing, so a lane equals its scalar step bit for bit up to the sign of a zero
result.

Statements (tuples):

- ``("set", name, expr)``: a new temporary;
- ``("min", name, expr)``: ``if name > expr: name = expr`` (``"max"``: ``<``);
- ``("if", cond, name, expr)``: ``name = expr`` where ``cond`` holds (``cond`` fully
  parenthesised with ``|``, ``==`` and ``>``: valid Python, numpy and C);
- ``("check", expr)``: the step fails (divergence: nothing committed) unless ``expr`` is
  finite; a lane that fails keeps its state;
- ``("commit", ((state, name), ...))``: the new state.

ADRC limits: the applied u is ``clip(clip(w, up - D, up + D), u_min, u_max)`` with w the
law's value, ``up`` the previous applied u and ``D = rate_limit * ts``. Clipping to two
intersecting intervals one after the other clips to their intersection, so this equals
"magnitude, then rate, then magnitude again"; where the two disagree (``up`` outside
``[u_min, u_max]``, e.g. after a reset at 0 or a bumpless start from such a u) the magnitude
limits win.

Generated source is registered in :mod:`linecache` under its file name, so tracebacks
show its lines; :func:`compiled` caches the code object per source text.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import linecache
import math
from collections.abc import Callable, Iterable, Sequence
from types import CodeType
from typing import Any

import numpy as np

__all__ = ["Program", "Constants", "LaneConstants", "ADRCCoefficients", "PIDCoefficients",
           "adrc_program", "pid_program", "step_program", "python_source", "lanes_source",
           "compiled", "run_factory", "lin"]

#: Renders one float constant as source text.
Literal = Callable[[float], str]
Statement = tuple[Any, ...]


class Constants:
    """The numbers of a program as literals (scalar Python, C): ``lit(value)``; a term
    ``c * x`` is dropped when c is 0 and written ``x`` when c is 1."""

    def __init__(self, lit: Literal = repr) -> None:
        self.lit = lit

    def text(self, value: Any) -> str:
        """Source text of the constant ``value``."""
        return self.lit(float(value))

    def term(self, value: Any, name: str) -> str | None:
        """Source text of ``value * name``, None when ``value`` is 0."""
        if value == 0.0:
            return None
        return name if value == 1.0 else f"{self.text(value)} * {name}"


class LaneConstants(Constants):
    """The numbers of N lanes (arrays (N,)) as names ``K0, K1, ...`` bound in
    :attr:`bindings` (a float when every lane holds the same bits): the source depends on
    the shape of the lanes only. A term is dropped when its coefficient is 0 in every lane,
    written ``x`` when it is 1 in every lane."""

    def __init__(self) -> None:
        super().__init__()
        self.bindings: dict[str, Any] = {}

    def text(self, value: Any) -> str:
        arr = np.array(np.atleast_1d(value), dtype=float)
        bits = arr.view(np.uint64)
        name = f"K{len(self.bindings)}"
        self.bindings[name] = float(arr[0]) if bool(np.all(bits == bits[0])) else arr
        return name

    def term(self, value: Any, name: str) -> str | None:
        arr = np.asarray(value, dtype=float)
        if bool(np.all(arr == 0.0)):
            return None
        return name if bool(np.all(arr == 1.0)) else f"{self.text(arr)} * {name}"


def lin(coefs: Iterable[Any], names: Iterable[str], k: Constants) -> str:
    """Source text of ``sum(c * v)`` over the terms ``k`` keeps, left to right."""
    terms = [t for c, v in zip(coefs, names) if (t := k.term(c, v)) is not None]
    return " + ".join(terms) if terms else k.text(0.0)


@dataclasses.dataclass(frozen=True)
class Program:
    """The step of one design (or of a group of lanes) as statements.

    Attributes
    ----------
    states : tuple of str
        Every state variable. ADRC: the ESO state ``x0 ... xn`` (output-form coordinates
        ``z``), ``up`` (the previous applied u), and for the incremental form ``ffp`` (the
        previous reference term) and, with the predictive observer, ``d0 ... dn`` (the last
        state increment). PID: ``ip`` (integrator), ``dp`` (filtered derivative term),
        ``yp`` (previous measurement), ``up``.
    eso : tuple of str
        The states the controller's ``state`` shows (ADRC: the ESO; PID: ``ip, dp``).
    rd : tuple of str
        Names of the reference derivatives ``rd0 ...``.
    measured : str
        Expression of the signal ``v`` in ``r`` and ``y`` (ADRC: what the ESO measures;
        PID: the error ``r - y``).
    body : tuple of statements
        From ``v`` to the committed state; the result is the temporary ``u``.
    reset : tuple of (state, expression in y0)
    unclipped : str
        Name of the unclipped u (for the divergence report).
    new : tuple of str
        Names of the new state shown (for the divergence report).
    """

    states: tuple[str, ...]
    eso: tuple[str, ...]
    rd: tuple[str, ...]
    measured: str
    body: tuple[Statement, ...]
    reset: tuple[tuple[str, str], ...]
    unclipped: str
    new: tuple[str, ...]


# --- the ADRC step -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ADRCCoefficients:
    """The numbers of an ADRC step and what decides its statements, for one design (floats)
    or for N lanes of one order, observer and form (an array (N,) in place of each number).

    Attributes
    ----------
    order, observer, form
        As in :class:`adrc_mj.kernel.design.ADRCDesign`.
    ref_derivatives : int
        m, the reference derivatives the step reads (the most any lane uses).
    structures : frozenset of str
        The structures present ("output", "error").
    limits : (bool, bool, bool)
        Whether the rate band, u_max and u_min lines are present (finite in some lane).
    Ad, Bd, l, g, g_ref, b0, rate_step, u_max, u_min
        The design's numbers (:class:`adrc_mj.kernel.design.ADRCDesign`); lanes: stacked along the
        last axis, ``g_ref`` padded with zeros to m+1 rows (empty when no lane has a
        reference channel).
    error : float or ndarray
        1.0 for eADRC (the ESO measures ``y - r``), 0.0 for oADRC.
    """

    order: int
    observer: str
    form: str
    ref_derivatives: int
    structures: frozenset[str]
    limits: tuple[bool, bool, bool]
    Ad: Any
    Bd: Any
    l: Any  # noqa: E741  (the paper's name)
    g: Any
    g_ref: Any
    b0: Any
    rate_step: Any
    u_max: Any
    u_min: Any
    error: Any

    @classmethod
    def of(cls, d: Any) -> ADRCCoefficients:
        """The coefficients of one discrete :class:`adrc_mj.kernel.design.ADRCDesign`."""
        if d.ts is None:
            raise ValueError("a discrete step needs a sample time: design.ts is None")
        limits = (math.isfinite(d.rate_limit), math.isfinite(d.u_max), math.isfinite(d.u_min))
        return cls(d.order, d.observer, d.form, d.ref_derivatives, frozenset([d.structure]),
                   limits, d.Ad, d.Bd, d.l, d.g, d.g_ref, d.b0, d.rate_step, d.u_max,
                   d.u_min, 0.0 if d.kind.reference_channel else 1.0)

    @classmethod
    def lanes(cls, designs: Sequence[Any]) -> ADRCCoefficients:
        """The coefficients of N lanes (designs of one order, observer and form)."""
        one = [cls.of(d) for d in designs]
        first = one[0]
        if any((c.order, c.observer, c.form) != (first.order, first.observer, first.form)
               for c in one):
            raise ValueError("lanes of one step must share order, observer and form")
        m = max(c.ref_derivatives for c in one)
        structures = frozenset().union(*(c.structures for c in one))
        g_ref = np.zeros((m + 1 if "output" in structures else 0, len(one)))
        for i, c in enumerate(one):
            g_ref[: len(c.g_ref), i] = c.g_ref
        limits = tuple(any(c.limits[j] for c in one) for j in range(3))

        def stack(name: str) -> np.ndarray:
            return np.moveaxis(np.array([getattr(c, name) for c in one], dtype=float), 0, -1)

        return cls(first.order, first.observer, first.form, m, structures,
                   (limits[0], limits[1], limits[2]), stack("Ad"), stack("Bd"), stack("l"),
                   stack("g"), g_ref, stack("b0"), stack("rate_step"), stack("u_max"),
                   stack("u_min"), stack("error"))

    @property
    def corrected(self) -> bool:
        """Incremental form with limits: the anti-windup correction of the estimate."""
        return self.form == "incremental" and any(self.limits)


def _measured(c: ADRCCoefficients, k: Constants) -> str:
    """The signal the ESO measures: ``y`` (oADRC), ``y - r`` (eADRC, ``= -e``); lanes of
    both: ``y - E * r`` with E 1 in an eADRC lane, 0 in an oADRC lane."""
    if c.structures == {"output"}:
        return "y"
    if c.structures == {"error"}:
        return "y - r"
    return f"y - {k.text(c.error)} * r"


def _limits(c: ADRCCoefficients, k: Constants) -> list[Statement]:
    """The clipping statements of u: rate band around ``up``, then magnitude (see above)."""
    rate, upper, lower = c.limits
    out: list[Statement] = []
    if rate:
        step = k.text(c.rate_step)
        out += [("min", "u", f"up + {step}"), ("max", "u", f"up - {step}")]
    if upper:
        out.append(("min", "u", k.text(c.u_max)))
    if lower:
        out.append(("max", "u", k.text(c.u_min)))
    return out


def _model_row(c: ADRCCoefficients, i: int, x: Sequence[str], u: str, k: Constants) -> str:
    """Row i of ``Ad x + Bd u``."""
    return lin([*c.Ad[i], c.Bd[i]], [*x, u], k)


def _current(c: ADRCCoefficients, k: Constants, x: list[str],
             new: list[str]) -> list[Statement]:
    """The observer of the current form: ``xm = Ad x + Bd up``, ``s = xm + L (v - xm0)``."""
    out: list[Statement] = [("set", f"m{i}", _model_row(c, i, x, "up", k))
                            for i in range(len(x))]
    out.append(("set", "innov", "v - m0"))
    out += [("set", new[i], f"m{i} + {k.text(c.l[i])} * innov") for i in range(len(x))]
    return out


def _predictive(c: ADRCCoefficients, k: Constants, x: list[str],
                new: list[str]) -> list[Statement]:
    """The observer of the predictive form: ``s = Ad x + Bd u + L (v - x0)``."""
    return [("set", "innov", f"v - {x[0]}")] + [
        ("set", new[i], f"{_model_row(c, i, x, 'u', k)} + {k.text(c.l[i])} * innov")
        for i in range(len(x))]


def _law(c: ADRCCoefficients, k: Constants, rds: list[str], names: Sequence[str]) -> str:
    """``g_ref . (r, rd) - g . names`` (eqn:ADRC_CT_SS_Controller; no reference terms for
    eADRC, eqn:eADRC_CT_SS_Controller in output-form coordinates)."""
    ff = lin(c.g_ref, ["r", *rds], k) if len(c.g_ref) else ""
    return f"{ff} - ({lin(c.g, names, k)})"


@dataclasses.dataclass(frozen=True)
class _Names:
    """Names of the old and new ESO state and the derivatives."""

    x: list[str]
    new: list[str]
    rd: list[str]


Built = tuple[list[Statement], list[tuple[str, str]], str]


def adrc_program(c: ADRCCoefficients, k: Constants) -> Program:
    """The statements of the discrete ADRC step of the coefficients ``c``, numbers rendered
    by ``k``.

    Positional form: ``u[k] = clip(g_ref . (r, rd) - g . xhat)`` with ``g = (k^T 1) / b0``.
    Incremental form: ``u[k] = clip(up + du)`` with ``du = (ff[k] - ff[k-1]) - g . (xhat[k] -
    xhat[k-1])``, the increments of the reference term ``ff = g_ref . (r, rd)`` and of the
    ESO state; equal to the positional u while no limit acts. When a limit acts
    (``u != w``), the disturbance estimate is moved by ``b0 (w - u)`` so that the law at the
    state gives the applied u: the increments go on from the applied u (no stale offset, no
    windup), and the ESO, fed the applied u as always, corrects the estimate from there. This
    is the anti-windup of the transfer-function form (:mod:`adrc_mj.linear.tf_controller`, whose
    accumulator holds the applied u): under limits the two give the same u.
    """
    n1 = c.order + 1
    names = _Names([f"x{i}" for i in range(n1)], [f"s{i}" for i in range(n1)],
                   [f"rd{j}" for j in range(c.ref_derivatives)])
    incremental, predictive = c.form == "incremental", c.observer == "predictive"
    states = [*names.x, "up"] + (["ffp"] if incremental else [])
    states += [f"d{i}" for i in range(n1)] if incremental and predictive else []
    zero = k.text(0.0)
    reset = [(names.x[0], "y0"), *((s, zero) for s in states[1:])]
    if incremental:  # the previous law value ffp - g . x is the previous u, 0
        g0 = k.text(c.g[0])
        reset = [(s, f"{g0} * y0" if s == "ffp" else e) for s, e in reset]
    build = {(False, False): _positional_current, (False, True): _positional_predictive,
             (True, False): _incremental_current, (True, True): _incremental_predictive}
    body, commit, unclipped = build[incremental, predictive](c, k, names)
    return Program(tuple(states), tuple(names.x), tuple(names.rd), _measured(c, k),
                   (*body, ("commit", tuple(commit))), tuple(reset), unclipped,
                   tuple(names.new))


def step_program(d: Any, lit: Literal = repr) -> Program:
    """The statements of the step of the discrete :class:`adrc_mj.kernel.design.ADRCDesign` ``d``
    with its numbers as literals ``lit(value)`` (see :func:`adrc_program`)."""
    return adrc_program(ADRCCoefficients.of(d), Constants(lit))


def _positional_current(c: ADRCCoefficients, k: Constants, n: _Names) -> Built:
    """xm = Ad xhat[k-1] + Bd u[k-1]; xhat[k] = xm + L (v[k] - c xm); then u[k] from xhat[k].
    u weighs every new state with a nonzero gain, so ``isfinite(u)`` checks them all."""
    body = [*_current(c, k, n.x, n.new), ("set", "u", _law(c, k, n.rd, n.new)),
            ("check", "u"), *_limits(c, k)]
    return body, [*zip(n.x, n.new), ("up", "u")], "u"


def _positional_predictive(c: ADRCCoefficients, k: Constants, n: _Names) -> Built:
    """u[k] from xhat[k]; xhat[k+1] = Ad xhat[k] + Bd u[k] + L (v[k] - c xhat[k]). The check
    is on ``w + s0 + s1 + ...`` (a sum that overflows only when some value is beyond about
    1e307: counted as divergence too)."""
    body = [("set", "u", _law(c, k, n.rd, n.x)), ("set", "w", "u"), *_limits(c, k),
            *_predictive(c, k, n.x, n.new), ("check", f"w + {' + '.join(n.new)}")]
    return body, [*zip(n.x, n.new), ("up", "u")], "w"


def _increment(c: ADRCCoefficients, k: Constants, n: _Names,
               dx: Sequence[str]) -> list[Statement]:
    """``ff``, ``w = up + ((ff - ffp) - g . dx)`` and u = w limited."""
    ff = lin(c.g_ref, ["r", *n.rd], k) if len(c.g_ref) else k.text(0.0)
    return [("set", "ff", ff), ("set", "w", f"up + ((ff - ffp) - ({lin(c.g, dx, k)}))"),
            ("set", "u", "w"), *_limits(c, k)]


def _correction(c: ADRCCoefficients, k: Constants, last: str) -> list[Statement]:
    """``c = last + b0 (w - u)``: the law at the corrected state gives the applied u (only
    when a limit exists)."""
    return [("set", "c", f"{last} + {k.text(c.b0)} * (w - u)")] if c.corrected else []


def _incremental_current(c: ADRCCoefficients, k: Constants, n: _Names) -> Built:
    """The current observer, then u from the increments ``s - x`` of its state."""
    observer = _current(c, k, n.x, n.new)
    body = [*observer, *_increment(c, k, n, [f"({s} - {o})" for s, o in zip(n.new, n.x)])]
    fix = _correction(c, k, n.new[-1])
    body += [*fix, ("check", "w + c" if fix else "w")]
    commit = [*zip(n.x[:-1], n.new[:-1]), (n.x[-1], "c" if fix else n.new[-1]), ("up", "u"),
              ("ffp", "ff")]
    return body, commit, "w"


def _incremental_predictive(c: ADRCCoefficients, k: Constants, n: _Names) -> Built:
    """u from the last increment ``d`` of the state, then the predictive observer from the
    (corrected) state; the new increment is ``s - x``."""
    n1 = len(n.x)
    body = _increment(c, k, n, [f"d{i}" for i in range(n1)])
    fix = _correction(c, k, n.x[-1])
    xc = [*n.x[:-1], "c"] if fix else n.x
    incs = [f"e{i}" for i in range(n1)]
    body += [*fix, *_predictive(c, k, xc, n.new),
             *(("set", incs[i], f"{n.new[i]} - {xc[i]}") for i in range(n1)),
             ("check", f"w + {' + '.join(n.new)} + {' + '.join(incs)}")]
    commit = [*zip(n.x, n.new), ("up", "u"), ("ffp", "ff"),
              *((f"d{i}", incs[i]) for i in range(n1))]
    return body, commit, "w"


# --- the PID step --------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class PIDCoefficients:
    """The numbers of a PID step (:class:`adrc_mj.kernel.design.PIDDesign`), floats or arrays (N,).

    ``a = tau / (tau + ts)`` and ``den = tau + ts`` (backward Euler of the derivative filter),
    ``ki_ts = ki * ts``; ``limits``: whether the u_min and u_max lines are present.
    """

    kp: Any
    ki_ts: Any
    kd: Any
    a: Any
    den: Any
    u_min: Any
    u_max: Any
    limits: tuple[bool, bool]

    @classmethod
    def of(cls, p: Any) -> PIDCoefficients:
        """The coefficients of one :class:`adrc_mj.kernel.design.PIDDesign`."""
        tau, ts = p.derivative_filter_tau, p.ts
        return cls(p.kp, p.ki * ts, p.kd, tau / (tau + ts), tau + ts, p.u_min, p.u_max,
                   (math.isfinite(p.u_min), math.isfinite(p.u_max)))

    @classmethod
    def lanes(cls, designs: Sequence[Any]) -> PIDCoefficients:
        """The coefficients of N lanes."""
        one = [cls.of(p) for p in designs]
        values = {f.name: np.array([getattr(c, f.name) for c in one], dtype=float)
                  for f in dataclasses.fields(cls) if f.name != "limits"}
        limits = (any(c.limits[0] for c in one), any(c.limits[1] for c in one))
        return cls(**values, limits=limits)


def pid_program(c: PIDCoefficients, k: Constants) -> Program:
    """The statements of the discrete PID step (:class:`adrc_mj.kernel.design.PIDDesign`).

    ``u = clip(kp e + i + d)`` with ``e = r - y`` (the measured signal ``v``), the derivative
    term ``d`` the backward-Euler discretisation of ``kd s / (tau s + 1)`` acting on ``-y``
    (no derivative kick on a reference step) and the integrator advanced by ``ki ts e`` only
    while u is unclipped or e drives it back out of saturation (conditional integration,
    anti-windup; which sign of e does depends on the sign of the gains).
    """
    lower, upper = c.limits
    direction = np.where(np.asarray(c.ki_ts) < 0.0, -1.0, 1.0)  # the sign of the gains
    body: list[Statement] = [
        ("set", "d", f"{k.text(c.a)} * dp - {k.text(c.kd)} * (y - yp) / {k.text(c.den)}"),
        ("set", "w", f"{k.text(c.kp)} * v + ip + d"),
        ("set", "u", "w"),
        *([("max", "u", k.text(c.u_min))] if lower else []),
        *([("min", "u", k.text(c.u_max))] if upper else []),
        ("set", "i", "ip"),
        ("if", f"(u == w) | ((u > w) == ({k.term(direction, 'v')} > 0.0))", "i",
         f"ip + {k.text(c.ki_ts)} * v"),
        ("check", "w + i"),  # w holds d; beyond about 1e307 counts as divergence
        ("commit", (("ip", "i"), ("dp", "d"), ("yp", "y"), ("up", "u")))]
    zero = k.text(0.0)
    return Program(("ip", "dp", "yp", "up"), ("ip", "dp"), (), "r - y", tuple(body),
                   (("ip", zero), ("dp", zero), ("yp", "y0"), ("up", zero)), "w", ("i", "d"))


# --- rendering -----------------------------------------------------------------------


def _python_statement(s: Statement, fail: str) -> list[str]:
    """One statement as scalar Python lines (the commit one assignment a line: the values
    are temporaries, and single stores are faster than unpacking a tuple of four or more)."""
    kind = s[0]
    if kind == "set":
        return [f"{s[1]} = {s[2]}"]
    if kind in ("min", "max"):
        return [f"if {s[1]} {'>' if kind == 'min' else '<'} {s[2]}: {s[1]} = {s[2]}"]
    if kind == "if":
        return [f"if {s[1]}: {s[2]} = {s[3]}"]
    if kind == "check":
        return [f"if not isfinite({s[1]}): {fail}"]
    return [f"{name} = {value}" for name, value in s[1]]


def python_source(p: Program, *, cast: bool = False) -> str:
    """Python source of ``factory(isfinite, finite_reals, bad_input, diverged, cast)`` returning
    ``(step, reset, load, get_state)``; ``cast`` (e.g. ``numpy.float32``) is applied to every
    input when ``cast`` is True (the float32 twin).

    ``step(r, y, rd)`` checks its inputs: floats by ``x - x == 0.0`` (finite), anything else
    by ``finite_reals(*inputs)`` (:func:`adrc_mj.core.validation.finite_reals`: no bool, Decimal
    or int too large for a float); ``bad_input`` raises for a refused value or a wrong count
    of derivatives. It then runs the body and commits only when the checks pass
    (``diverged(count, up, new_state, unclipped_u)`` raises).
    """
    m, rds = len(p.rd), list(p.rd)
    state = ", ".join(p.states)
    fail = f"diverged(count, up, [{', '.join(p.new)}], {p.unclipped})"
    inputs = ["r", "y", *rds]
    bad = f"bad_input(r, y, rd, {m})"
    floats = " is ".join(["F", *(f"{c}.__class__" for c in inputs)])
    lines = [
        "def factory(isfinite, finite_reals, bad_input, diverged, cast, F=float):",
        f"    {state}, count = {', '.join(['0.0'] * len(p.states))}, 0",
        "    def step(r, y, rd=()):",
        f"        nonlocal {state}, count",
        "        try:",
        f"            {', '.join(rds)}, = rd" if m else f"            if len(rd): {bad}",
        "        except (TypeError, ValueError):",
        f"            {bad}",
        # floats: x - x is 0.0 exactly when x is finite (inf - inf and NaN give NaN)
        f"        if {floats}:",
        f"            if not ({' and '.join(f'{c} - {c} == 0.0' for c in inputs)}): {bad}",
        f"        elif not finite_reals({', '.join(inputs)}): {bad}",
        *([f"        {', '.join(inputs)} = {', '.join(f'cast({c})' for c in inputs)}"]
          if cast else []),
        f"        v = {p.measured}",
        *(f"        {line}" for s in p.body for line in _python_statement(s, fail)),
        "        count += 1",
        "        return u",
        "    def reset(y0):",
        f"        nonlocal {state}, count",
        *(["        y0 = cast(y0)"] if cast else []),
        f"        {state}, count = {', '.join(e for _, e in p.reset)}, 0",
        "    def load(values):",
        f"        nonlocal {state}",
        f"        {state}, = values",
        "    def get_state():",
        f"        return [{', '.join(p.eso)}]",
        "    return step, reset, load, get_state",
    ]
    return "\n".join(lines)


def _lanes_statement(s: Statement) -> list[str]:
    """One statement as numpy lines over arrays (N,): ``ok`` holds the lanes still valid."""
    kind = s[0]
    if kind == "set":
        return [f"{s[1]} = {s[2]}"]
    if kind in ("min", "max"):
        return [f"{s[1]} = {'minimum' if kind == 'min' else 'maximum'}({s[1]}, {s[2]})"]
    if kind == "if":
        return [f"{s[2]} = where({s[1]}, {s[3]}, {s[2]})"]
    if kind == "check":
        return [f"ok = ok & isfinite({s[1]})"]
    return ["if ok.all():", *(f"    {name} = {value}" for name, value in s[1]), "else:",
            *(f"    {name} = where(ok, {value}, {name})" for name, value in s[1])]


def lanes_source(p: Program) -> str:
    """Python source of ``factory(where, minimum, maximum, isfinite, full)`` returning
    ``(step, reset, get_state)`` of N lanes; the numbers are the free names of
    :class:`LaneConstants` (module globals of the executed source).

    ``step(r, y, rd, ok)``: ``r, y`` arrays (N,), ``rd`` the m derivative rows (N,) each,
    ``ok`` the lanes that may change (a fresh bool array). Returns ``(up, ok)``: the applied
    u per lane (a lane not ok keeps its state and returns its previous u) and the lanes whose
    step passed its checks. ``reset(y0)`` (``full(value)``: an array (N,) of it), inputs
    checked by the caller.
    """
    state = ", ".join(p.states)
    return "\n".join([
        "def factory(where, minimum, maximum, isfinite, full):",
        f"    {state} = {', '.join(['None'] * len(p.states))}",
        "    def step(r, y, rd, ok):",
        f"        nonlocal {state}",
        *([f"        {', '.join(p.rd)}, = rd"] if p.rd else []),
        f"        v = {p.measured}",
        *(f"        {line}" for s in p.body for line in _lanes_statement(s)),
        "        return up, ok",
        "    def reset(y0):",
        f"        nonlocal {state}",
        *(f"        {s} = full({e})" for s, e in p.reset),
        "    def get_state():",
        f"        return [{', '.join(p.eso)}]",
        "    return step, reset, get_state",
    ])


@functools.lru_cache(maxsize=512)
def compiled(source: str, what: str) -> CodeType:
    """The code object of generated ``source`` (cached per source text), its file name
    ``<adrc_mj generated: WHAT HASH>``."""
    digest = hashlib.sha1(source.encode()).hexdigest()[:12]
    return compile(source, f"<adrc_mj generated: {what} {digest}>", "exec")


def run_factory(source: str, what: str, bindings: dict[str, Any] | None = None) -> Any:
    """Execute the generated module ``source`` (globals: ``bindings``) and return its
    ``factory``; the source is registered in :mod:`linecache` under the code's file name, so
    tracebacks (and coverage) show its lines."""
    code = compiled(source, what)
    linecache.cache[code.co_filename] = (len(source), None, source.splitlines(True),
                                         code.co_filename)
    namespace: dict[str, Any] = dict(bindings or {})
    exec(code, namespace)  # noqa: S102  (our own generated source)
    return namespace["factory"]
