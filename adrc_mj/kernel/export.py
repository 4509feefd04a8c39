"""C99 export of a discrete state-space ADRC: ``to_c(controller, name, out_dir)``.

The C step is rendered from the statements of :func:`adrc_mj.kernel.codegen.step_program`, the ones
the Python step is generated from, with the gains as hex-float constants: the same
operations in the same order, so compiled without floating-point contraction
(``-ffp-contract=off``, no fast-math) on an IEEE-754 target its u equals the Python
controller's bit for bit in double precision. In float precision it equals the float32 twin
of the Python step (:class:`Float32Twin`, the same statements on ``numpy.float32``).

The generated files need only ``<math.h>`` (``isfinite``) and ``<stddef.h>`` (``NULL``): no
allocation, no other library call. Per sample::

    name_state st;            /* one per controller instance */
    name_init(&st);           /* at rest at y = 0; or name_reset(&st, y0) */
    int rc = name_step(&st, r, y, rd, &u);   /* rd: the reference derivatives, or NULL */

``name_step`` returns ``NAME_OK`` (0), ``NAME_BAD_INPUT`` (1, a non-finite input or a
missing ``rd``) or ``NAME_DIVERGED`` (2, the new state or u would not be finite); on an error
it writes no u and keeps its state, as the Python step raises and keeps it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from adrc_mj.kernel import codegen
from adrc_mj.core.atomic import PathArg, atomic_files, check_writable
from adrc_mj.kernel.controllers import raise_bad_input
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.core.errors import DivergenceError
from adrc_mj.core.protocols import Controller, ControllerDesign
from adrc_mj.core.validation import finite_reals, integer

__all__ = ["PRECISIONS", "MAX_NAME_LENGTH", "MAX_ORDER", "STANDARD_HEADERS", "to_c", "c_sources", "c_literal", "Float32Twin"]

#: C type of each precision.
PRECISIONS = {"double": "double", "float": "float"}
_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while".split())
#: The C standard library's headers: NAME.h must not shadow one (nor take its guard).
STANDARD_HEADERS = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal "
    "stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath "
    "threads time uchar wchar wctype".split())
#: Longest name: ``NAME.<pid>.partial.h`` (pid up to 10 digits) within 255 bytes, the file
#: name limit of Linux, macOS and Windows file systems.
MAX_NAME_LENGTH = 255 - len(".4294967295.partial.h")
#: Highest order exported (a stated bound, well above the orders 1-4 the tuning assistant
#: designs: the step has about (n+1)^2 multiply-adds per sample).
MAX_ORDER = 10


def c_literal(value: float, precision: str = "double") -> str:
    """``value`` as an exact C99 hex-float constant (``0x1.8p+1``; float: rounded to the
    nearest float and suffixed ``f``)."""
    if precision == "float":
        return float.hex(float(np.float32(value))) + "f"
    return float.hex(float(value))


def _design_of(controller: Controller | ControllerDesign) -> ADRCDesign | PIDDesign:
    """The discrete state-space ADRC or PID design of ``controller`` (or a design), else
    ValueError."""
    design = controller if isinstance(controller, (ADRCDesign, PIDDesign)) else getattr(
        controller, "design", None)
    label = getattr(controller, "label", "")
    if not isinstance(design, (ADRCDesign, PIDDesign)) or str(label).endswith("-TF"):
        raise ValueError(f"controller must be a state-space ADRC (OutputADRC, ErrorADRC or an "
                         f"ADRCDesign) or a PID (PID or a PIDDesign); the transfer-function "
                         f"form and other controllers are not exported, got {controller!r}"
                         [:400])
    if design.ts is None:
        raise ValueError("controller must be discrete: its design has ts=None")
    return design


def _program(d: ADRCDesign | PIDDesign, lit: codegen.Literal) -> codegen.Program:
    """The statements of the design's step with its numbers rendered by ``lit``."""
    if isinstance(d, PIDDesign):
        return codegen.pid_program(codegen.PIDCoefficients.of(d), codegen.Constants(lit))
    return codegen.step_program(d, lit)


def _check_name(name: Any) -> str:
    """``name`` if it makes a safe C prefix and file name, else ValueError saying why."""
    if not (isinstance(name, str) and _IDENTIFIER.fullmatch(name)):
        raise ValueError(f"name must be a C identifier of letters, digits and _ that starts "
                         f"with a letter (a leading _ is reserved to the C implementation), "
                         f"got {name!r}")
    if name in _KEYWORDS or name.lower() in STANDARD_HEADERS:
        raise ValueError(f"name must be a C identifier that is not a keyword nor the name of a "
                         f"standard header (NAME.h would shadow <{name.lower()}.h>), got "
                         f"{name!r}")
    if len(name) > MAX_NAME_LENGTH:
        raise ValueError(f"name must have at most {MAX_NAME_LENGTH} characters (its temporary "
                         f"file NAME.<pid>.partial.h must fit 255 bytes), got {len(name)}")
    return name


def _c_state(name: str) -> str:
    """The struct member of a state variable of :class:`adrc_mj.kernel.codegen.Program`."""
    match = re.fullmatch(r"([xd])(\d+)", name)
    return f"st->{match.group(1)}[{match.group(2)}]" if match else f"st->{name}"


def _c_statement(s: codegen.Statement, t: str, prefix: str) -> list[str]:
    """One statement as C lines (temporaries declared where set)."""
    kind = s[0]
    if kind == "set":
        return [f"{t} {s[1]} = {s[2]};"]
    if kind in ("min", "max"):
        return [f"if ({s[1]} {'>' if kind == 'min' else '<'} {s[2]}) {s[1]} = {s[2]};"]
    if kind == "if":
        return [f"if ({s[1]}) {s[2]} = {s[3]};"]
    if kind == "check":
        return [f"if (!isfinite({s[1]})) return {prefix}_DIVERGED;"]
    return [f"{_c_state(state)} = {value};" for state, value in s[1]]


#: Comments of the state struct's members.
_MEMBERS = {"x": "ESO state (output-form coordinates z; eADRC: -xhat_e)",
            "up": "the previous applied u", "ffp": "the previous reference term of the law",
            "d": "the last increment of the ESO state", "ip": "integrator term",
            "dp": "filtered derivative term", "yp": "the previous measurement"}


def _members(p: codegen.Program, t: str) -> list[str]:
    """The struct members of the program's states (``x0..xn`` and ``d0..dn`` as arrays)."""
    out = []
    for state in p.states:
        match = re.fullmatch(r"([xd])(\d+)", state)
        if match is None:
            out.append(f"    {t} " + f"{state};".ljust(7) + f"/* {_MEMBERS[state]} */")
        elif match.group(2) == "0":
            size = sum(bool(re.fullmatch(match.group(1) + r"\d+", s)) for s in p.states)
            out.append(f"    {t} {match.group(1)}[{size}];  /* {_MEMBERS[match.group(1)]} */")
    return out


def _header(d: ADRCDesign | PIDDesign, name: str, t: str, p: codegen.Program) -> str:
    up = name.upper()
    members = _members(p, t)
    config = ", ".join(f"{k}={v!r}" for k, v in d.config().items())
    return "\n".join([
        f"/* {name}.h: generated by adrc_mj.kernel.export, do not edit.",
        f" * {config}",
        f" * {name}_step: u from r, y and rd (the reference derivatives, NULL if none);",
        f" * returns {up}_OK, or {up}_BAD_INPUT / {up}_DIVERGED keeping the state and writing",
        " * no u. */",
        f"#ifndef {up}_H", f"#define {up}_H", "",
        f"#define {up}_OK 0", f"#define {up}_BAD_INPUT 1", f"#define {up}_DIVERGED 2",
        f"#define {up}_REF_DERIVATIVES {d.ref_derivatives}",
        f"#define {up}_TS {c_literal(d.ts or 0.0)}  /* sample time (s) */", "",
        "typedef struct {", *members, f"}} {name}_state;", "",
        f"void {name}_init({name}_state *st);",
        f"void {name}_reset({name}_state *st, {t} y0);",
        f"int {name}_step({name}_state *st, {t} r, {t} y, const {t} *rd, {t} *u_out);", "",
        f"#endif /* {up}_H */", ""])


def _source(d: ADRCDesign | PIDDesign, name: str, t: str, p: codegen.Program, precision: str) -> str:
    up = name.upper()
    # the states read by the body (a commit's targets are written, not read)
    text = " ".join(str(part) for s in p.body
                    for part in ([v for _, v in s[1]] if s[0] == "commit" else s[1:]))
    used = set(re.findall(r"[A-Za-z_]\w*", text))
    m = len(p.rd)
    inputs = [f"isfinite({v})" for v in ("r", "y", *p.rd)]
    body = [
        *([f"    if (rd == NULL) return {up}_BAD_INPUT;"] if m else ["    (void)rd;"]),
        *(f"    const {t} {v} = rd[{j}];" for j, v in enumerate(p.rd)),
        f"    if (!({' && '.join(inputs)})) return {up}_BAD_INPUT;",
        *(f"    const {t} {s} = {_c_state(s)};" for s in p.states if s in used),
        f"    const {t} v = {p.measured};",
        *(f"    {line}" for s in p.body for line in _c_statement(s, t, up)),
        "    *u_out = u;", f"    return {up}_OK;"]
    reset = [f"    {_c_state(s)} = {e};" for s, e in p.reset]
    return "\n".join([
        f"/* {name}.c: generated by adrc_mj.kernel.export ({d.label}, {precision}), do not edit.",
        " * Compile without floating-point contraction (-ffp-contract=off), no fast-math. */",
        f'#include "{name}.h"', "", "#include <math.h>", "#include <stddef.h>", "",
        f"void {name}_reset({name}_state *st, {t} y0)", "{", *reset, "}", "",
        f"void {name}_init({name}_state *st)", "{", f"    {name}_reset(st, {c_literal(0.0, precision)});",
        "}", "",
        f"int {name}_step({name}_state *st, {t} r, {t} y, const {t} *rd, {t} *u_out)", "{",
        *body, "}", ""])


def c_sources(controller: Controller | ControllerDesign, name: str, *,
              precision: str = "double") -> dict[str, str]:
    """``{"NAME.h": text, "NAME.c": text}`` of the controller (see :func:`to_c`)."""
    d, name = _design_of(controller), _check_name(name)
    if isinstance(d, ADRCDesign):
        integer("order", d.order, 1, MAX_ORDER)
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {tuple(PRECISIONS)}, got {precision!r}")
    t = PRECISIONS[precision]
    p = _program(d, lambda v: c_literal(v, precision))
    return {f"{name}.h": _header(d, name, t, p), f"{name}.c": _source(d, name, t, p, precision)}


def to_c(controller: Controller | ControllerDesign, name: str, out_dir: PathArg, *,
         precision: str = "double") -> tuple[Path, Path]:
    """Write ``name.h`` and ``name.c`` (C99) of a discrete state-space ADRC into ``out_dir``.

    Parameters
    ----------
    controller : OutputADRC, ErrorADRC or ADRCDesign
        Any observer, structure, number of reference derivatives, form (positional /
        incremental), magnitude and rate limits. The transfer-function form is refused
        (export the state-space controller of the same design: ``ctrl.design.controller()``).
    name : str
        C identifier: the files' name and the prefix of the type, functions and macros.
    out_dir : str or path-like
        Folder (created if missing). The two files are written as one output
        (:func:`adrc_mj.core.atomic.atomic_files`): both new, or, if writing either fails, both
        as they were.
    precision : {"double", "float"}

    Returns
    -------
    (Path, Path)
        The header and the source.
    """
    sources = c_sources(controller, name, precision=precision)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir must be a folder, but {str(out)!r} is a file")
    paths = [check_writable(out / filename, "out_dir") for filename in sources]
    with atomic_files(paths) as tmps:
        for tmp, text in zip(tmps, sources.values()):
            tmp.write_text(text)
    return paths[0], paths[1]


class Float32Twin:
    """The Python step of a design computed in ``numpy.float32``: what the C step computes in
    float precision (same statements, constants rounded to float).

    ``step(r, y, rd)`` (inputs rounded to float32), ``reset(y0)``, ``state`` (the ESO state
    in output-form coordinates z). Bad input raises ValueError, divergence
    :class:`adrc_mj.core.errors.DivergenceError`, the state kept, as the double-precision step.
    """

    def __init__(self, controller: Controller | ControllerDesign) -> None:
        d = _design_of(controller)
        self.label = f"{d.label} (float32)"
        constants: dict[str, Any] = {}

        def lit(value: float) -> str:
            key = f"K{len(constants)}"
            constants[key] = np.float32(value)
            return key

        p = _program(d, lit)
        factory = codegen.run_factory(codegen.python_source(p, cast=True),
                                      f"float32 twin of {d.label}", constants)
        self._step: Callable[..., Any]
        self._step, self._reset, _, self._get_state = factory(
            math.isfinite, finite_reals, raise_bad_input, self._diverged, np.float32)
        self._reset(0.0)

    def _diverged(self, sample: int, last_u: Any, state: Sequence[Any], u: Any) -> NoReturn:
        raise DivergenceError(f"float32 twin of {self.label} diverged at sample {sample} "
                              f"(u = {u!r}); the previous state is kept", controller=self,
                              sample=sample, last_u=float(last_u), cause="not finite")

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> np.float32:
        """One sample in float32 (see the class docstring)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self._step(r, y, rd)

    def reset(self, y0: float = 0.0) -> None:
        """At rest at ``y0`` (rounded to float32), previous u 0."""
        self._reset(y0)

    @property
    def state(self) -> np.ndarray:
        """The ESO state (float32, output-form coordinates)."""
        return np.array(self._get_state(), dtype=np.float32)
