"""Software in the loop: compiled C controllers run as :class:`adrc_mj.core.protocols.Controller`.

:func:`load_c` builds the sources of a folder, the files :func:`adrc_mj.kernel.export.to_c` writes or
any hand-written C with the exporter's ABI, with the system compiler into a shared library
(cached by content) and wraps it through ``ctypes``: the closed loop of
:func:`adrc_mj.simulate` then runs the very code a board would run.

The ABI (``NAME`` a C identifier, ``T`` either ``double`` or ``float``), declared in
``NAME.h``::

    typedef struct { T x[n]; ... } NAME_state;   /* x (the ESO state) optional */
    #define NAME_OK 0 / NAME_BAD_INPUT 1 / NAME_DIVERGED 2   /* any distinct values */
    #define NAME_REF_DERIVATIVES m          /* length of rd */
    #define NAME_TS 0x1.0624dd2f1a9fcp-10   /* sample time (s); optional, else ts= */
    void NAME_init(NAME_state *st);
    void NAME_reset(NAME_state *st, T y0);
    int NAME_step(NAME_state *st, T r, T y, const T *rd, T *u_out);

A step that returns ``NAME_BAD_INPUT`` raises ValueError (naming the input), one that returns
``NAME_DIVERGED`` raises :class:`adrc_mj.core.errors.DivergenceError`, any other status a
RuntimeError: a status is never dropped. ``T = float`` rounds r, y and rd to float as the
board would; u comes back widened to double.

Exactness: the exported C compiled with ``-std=c99 -O2 -ffp-contract=off`` (the flags here)
computes the Python controller's u bit for bit in double; in float it equals
:class:`adrc_mj.kernel.export.Float32Twin` bit for bit.
"""

from __future__ import annotations

import ast
import ctypes
import hashlib
import math
import os
import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from adrc_mj.core.atomic import PathArg, atomic_file
from adrc_mj.kernel.controllers import raise_bad_input
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.core.errors import DivergenceError
from adrc_mj.core.protocols import Controller
from adrc_mj.core.validation import limit, real

__all__ = ["CController", "OneSampleDelay", "load_c", "build_library", "CFLAGS", "cache_dir"]

#: Compiler flags: C99, optimised, no floating-point contraction (no fused multiply-add), so
#: the exported step rounds as the Python one; no fast-math.
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-shared", "-fPIC")

_T = r"(double|float)"
_STEP = re.compile(rf"int\s+(\w+)_step\s*\(\s*(\w+)_state\s*\*\s*\w*\s*,\s*{_T}\s+\w*\s*,\s*{_T}"
                   rf"\s+\w*\s*,\s*const\s+{_T}\s*\*\s*\w*\s*,\s*{_T}\s*\*\s*\w*\s*\)")
_CONFIG = re.compile(r"^ \* (.*\border=.*\bb0=.*)$", re.M)


def cache_dir() -> Path:
    """Where built libraries are kept: ``$ADRC_MJ_CACHE/sil``, else
    ``$XDG_CACHE_HOME/adrc_mj/sil``, else ``~/.cache/adrc_mj/sil``."""
    if os.environ.get("ADRC_MJ_CACHE"):
        return Path(os.environ["ADRC_MJ_CACHE"]) / "sil"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "adrc_mj" / "sil"


class _Abi:
    """What the header declares: name, precision, reference derivatives, ts, state size."""

    def __init__(self, header: Path) -> None:
        text = header.read_text()
        self.header, self.text = header, text
        steps = [m for m in _STEP.finditer(text) if m.group(1) == m.group(2)]
        if len(steps) != 1:
            raise ValueError(f"header {str(header)!r} must declare one step function "
                             f"'int NAME_step(NAME_state *st, T r, T y, const T *rd, T *u)' "
                             f"with T double or float; found {len(steps)}")
        match = steps[0]
        self.name = name = match.group(1)
        if len(set(match.groups()[2:])) != 1:
            raise ValueError(f"{name}_step in {str(header)!r} must use one type T for r, y, "
                             f"rd and u, got {match.groups()[2:]}")
        self.ctype = match.group(3)
        missing = [f"{name.upper() if what.isupper() else name}_{what}" for what, pattern in (
            ("init", rf"void\s+{name}_init\s*\(\s*{name}_state\s*\*"),
            ("reset", rf"void\s+{name}_reset\s*\(\s*{name}_state\s*\*\s*\w*\s*,\s*"
                      rf"{self.ctype}\s+\w*\s*\)"),
            ("OK", rf"#define\s+{name.upper()}_OK\b"),
            ("BAD_INPUT", rf"#define\s+{name.upper()}_BAD_INPUT\b"),
            ("DIVERGED", rf"#define\s+{name.upper()}_DIVERGED\b"),
            ("REF_DERIVATIVES", rf"#define\s+{name.upper()}_REF_DERIVATIVES\b"))
            if not re.search(pattern, text)]
        if missing:
            raise ValueError(f"header {str(header)!r} lacks the ABI's {', '.join(missing)} "
                             f"(see adrc_mj.agents.sil)")
        self.has_ts = re.search(rf"#define\s+{name.upper()}_TS\b", text) is not None
        struct = re.search(rf"typedef\s+struct\s*\w*\s*\{{([^}}]*)\}}\s*{name}_state\s*;", text)
        first = re.match(rf"\s*(?:/\*.*?\*/\s*)*{self.ctype}\s+x\s*\[\s*(\d+)\s*\]\s*;",
                         struct.group(1), re.S) if struct else None
        self.n_state = int(first.group(1)) if first else 0

    def shim(self) -> str:
        """C glue compiled with the sources: a double interface of fixed names."""
        n, up, t = self.name, self.name.upper(), self.ctype
        ts = f"(double){up}_TS" if self.has_ts else "0.0"
        state = "\n".join([
            "void adrc_sil_state(const void *st, double *out) {",
            f"    int i; for (i = 0; i < {self.n_state}; ++i) "
            f"out[i] = (double)((const {n}_state *)st)->x[i];", "}"]) if self.n_state else ""
        return "\n".join([
            "#include <stddef.h>", f'#include "{self.header.name}"', "",
            f"size_t adrc_sil_state_size(void) {{ return sizeof({n}_state); }}",
            f"int adrc_sil_ref_derivatives(void) {{ return {up}_REF_DERIVATIVES; }}",
            f"double adrc_sil_ts(void) {{ return {ts}; }}",
            f"void adrc_sil_codes(int *c) {{ c[0] = {up}_OK; c[1] = {up}_BAD_INPUT; "
            f"c[2] = {up}_DIVERGED; }}",
            f"void adrc_sil_init(void *st) {{ {n}_init(({n}_state *)st); }}",
            f"void adrc_sil_reset(void *st, double y0) {{ {n}_reset(({n}_state *)st, "
            f"({t})y0); }}",
            "int adrc_sil_step(void *st, double r, double y, const double *rd, double *u) {",
            f"    {t} rdt[{up}_REF_DERIVATIVES > 0 ? {up}_REF_DERIVATIVES : 1], ut = 0;",
            "    int i, rc;",
            f"    for (i = 0; i < {up}_REF_DERIVATIVES; ++i) rdt[i] = ({t})rd[i];",
            f"    rc = {n}_step(({n}_state *)st, ({t})r, ({t})y, "
            f"{up}_REF_DERIVATIVES > 0 ? rdt : NULL, &ut);",
            f"    if (rc == {up}_OK) *u = (double)ut;", "    return rc;", "}", state, ""])

    def design(self) -> ADRCDesign | None:
        """The :class:`ADRCDesign` that :func:`adrc_mj.kernel.export.to_c` wrote into the header's
        comment, or None (hand-written code)."""
        match = _CONFIG.search(self.text)
        if match is None:
            return None
        fields: dict[str, Any] = {}
        for key, value in re.findall(r"(\w+)=('[^']*'|[^,]+)", match.group(1)):
            try:
                fields[key] = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                fields[key] = float(value)  # inf, -inf
        fields.pop("label", None)
        try:
            return ADRCDesign(**fields)
        except (TypeError, ValueError):
            return None


def _sources(path: PathArg, name: str | None) -> tuple[Path, list[Path]]:
    """The header of ``path`` (a folder or a ``.h`` file) and the ``.c`` files beside it."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"path must be a folder of C sources or a .h file, {str(p)!r} does "
                         f"not exist")
    folder = p if p.is_dir() else p.parent
    if p.is_dir():
        headers = sorted(folder.glob(f"{name}.h" if name else "*.h"))
        headers = [h for h in headers if _STEP.search(h.read_text())]
        if len(headers) != 1:
            raise ValueError(f"path {str(p)!r} must hold one header declaring NAME_step "
                             f"(give name= to choose), found {[h.name for h in headers]}")
        p = headers[0]
    sources = sorted(folder.glob("*.c"))
    if not sources:
        raise ValueError(f"path {str(folder)!r} holds no .c file to build")
    return p, sources


def build_library(abi: _Abi, sources: Sequence[Path], *, compiler: str | None = None,
                  cache: PathArg | None = None) -> Path:
    """Compile ``sources`` and the ABI's shim into a shared library in the cache (reused when
    sources, shim, compiler and flags are unchanged); returns its path.

    Raises
    ------
    ValueError
        No compiler found, or the compiler's error output.
    """
    cc = compiler or os.environ.get("CC") or "cc"
    exe = shutil.which(cc)
    if exe is None:
        raise ValueError(f"compiler must be an executable C compiler, {cc!r} not found "
                         f"(set CC or pass compiler=)")
    shim = abi.shim()
    digest = hashlib.sha256("\0".join([exe, *CFLAGS, shim, abi.text, *(
        f"{s.name}\0{s.read_text()}" for s in sources)]).encode()).hexdigest()[:24]
    lib = Path(cache) if cache is not None else cache_dir()
    lib = lib / f"{abi.name}-{digest}.so"
    if lib.exists():
        return lib
    lib.parent.mkdir(parents=True, exist_ok=True)
    shim_path = lib.with_suffix(".shim.c")
    with atomic_file(shim_path) as tmp:
        tmp.write_text(shim)
    with atomic_file(lib) as tmp:
        done = subprocess.run([exe, *CFLAGS, f"-I{abi.header.parent}", "-o", str(tmp),
                               *map(str, sources), str(shim_path), "-lm"],
                              capture_output=True, text=True)
        if done.returncode:
            raise ValueError(f"the C sources of {str(abi.header.parent)!r} do not compile "
                             f"({' '.join([cc, *CFLAGS])}):\n{done.stderr.strip()}")
    return lib


class CController:
    """A compiled C step as a :class:`adrc_mj.core.protocols.Controller` (made by :func:`load_c`).

    Attributes
    ----------
    ts : float
        Sample time (s).
    ref_derivatives : int
    u_min, u_max : float
        The limits of the exported design (the C step applies them), else as given (+-inf).
    precision : {"double", "float"}
    label : str
        ``C:NAME`` (an exported design: ``C:<case label>``).
    design : ADRCDesign or None
        The design the header was exported from (None for hand-written code).
    library : pathlib.Path
        The shared library built.
    """

    def __init__(self, abi: _Abi, library: Path, *, ts: float | None, u_min: float,
                 u_max: float, label: str | None) -> None:
        lib = ctypes.CDLL(str(library))
        self.library, self.name, self.precision = library, abi.name, abi.ctype
        self.source = str(abi.header.parent)
        self.design = abi.design()
        for fname, res, args in (
                ("adrc_sil_state_size", ctypes.c_size_t, []),
                ("adrc_sil_ref_derivatives", ctypes.c_int, []),
                ("adrc_sil_ts", ctypes.c_double, []),
                ("adrc_sil_codes", None, [ctypes.c_void_p]),
                ("adrc_sil_init", None, [ctypes.c_void_p]),
                ("adrc_sil_reset", None, [ctypes.c_void_p, ctypes.c_double]),
                ("adrc_sil_step", ctypes.c_int, [ctypes.c_void_p, ctypes.c_double,
                                                 ctypes.c_double, ctypes.c_void_p,
                                                 ctypes.c_void_p])):
            f = getattr(lib, fname)
            f.restype, f.argtypes = res, args
        if abi.n_state:
            lib.adrc_sil_state.restype = None
            lib.adrc_sil_state.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self._lib = lib
        self.ref_derivatives = int(lib.adrc_sil_ref_derivatives())
        self.ts = self._sample_time(abi, float(lib.adrc_sil_ts()), ts)
        codes = (ctypes.c_int * 3)()
        lib.adrc_sil_codes(codes)
        self._ok, self._bad, self._diverged = codes
        size = int(lib.adrc_sil_state_size())
        self._st = (ctypes.c_double * max(1, -(-size // 8)))()  # 8-byte aligned storage
        self._st_p = ctypes.addressof(self._st)
        self._rd = (ctypes.c_double * max(1, self.ref_derivatives))()
        self._rd_p = ctypes.addressof(self._rd)
        self._u = ctypes.c_double(0.0)
        self._u_p = ctypes.addressof(self._u)
        self._n_state = abi.n_state
        self._x = (ctypes.c_double * max(1, abi.n_state))()
        self._x_p = ctypes.addressof(self._x)
        d = self.design
        self.u_min, self.u_max = (d.u_min, d.u_max) if d is not None else (u_min, u_max)
        self.label = label or f"C:{d.label if d is not None else abi.name}"
        if d is not None:
            self.order = d.order
        self._c_step = lib.adrc_sil_step
        self.reset()

    @staticmethod
    def _sample_time(abi: _Abi, header_ts: float, ts: float | None) -> float:
        if ts is not None:
            ts = real("ts", ts, positive=True)
            if abi.has_ts and not math.isclose(ts, header_ts, rel_tol=1e-9, abs_tol=0.0):
                raise ValueError(f"ts must equal {abi.name.upper()}_TS = {header_ts!r} s of "
                                 f"{str(abi.header)!r} when given, got {ts!r}")
            return ts
        if not abi.has_ts:
            raise ValueError(f"ts must be given: {str(abi.header)!r} defines no "
                             f"{abi.name.upper()}_TS")
        return real(f"{abi.name.upper()}_TS", header_ts, positive=True)

    def reset(self, y0: float = 0.0) -> None:
        """``NAME_init`` then ``NAME_reset(y0)``: at rest at the first measurement."""
        y0 = real("y0", y0)
        self._lib.adrc_sil_init(self._st_p)
        self._lib.adrc_sil_reset(self._st_p, y0)
        self._sample, self._last_u = 0, 0.0

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        """``NAME_step``: u[k] from r[k], y[k] and rd[k] (the step's status checked)."""
        m, buf = self.ref_derivatives, self._rd
        try:
            if len(rd) != m:
                raise TypeError
            for i in range(m):
                buf[i] = rd[i]
            rc = self._c_step(self._st_p, r, y, self._rd_p, self._u_p)
        except (TypeError, ctypes.ArgumentError):
            raise_bad_input(r, y, rd, m)
        if rc != self._ok:
            self._fail(rc, r, y, rd)
        self._sample += 1
        self._last_u = u = self._u.value
        return u

    def _fail(self, rc: int, r: Any, y: Any, rd: Any) -> None:
        """Raise for a status other than NAME_OK (the C step kept its state)."""
        if rc == self._bad:
            raise_bad_input(r, y, rd, self.ref_derivatives)
            raise ValueError(f"{self.name}_step refused the input (r = {r!r}, y = {y!r}, "
                             f"rd = {rd!r}) as {self.precision}: not finite in that precision")
        if rc == self._diverged:
            raise DivergenceError(
                f"the loop diverged: C controller {self.label} at sample {self._sample}: "
                f"{self.name}_step returned {self.name.upper()}_DIVERGED (last finite u = "
                f"{self._last_u!r}); the previous state is kept", controller=self,
                sample=self._sample, last_u=self._last_u, cause="C step diverged")
        raise RuntimeError(f"{self.name}_step returned the unknown status {rc} at sample "
                           f"{self._sample} (the ABI's statuses: {self._ok}, {self._bad}, "
                           f"{self._diverged})")

    @property
    def state(self) -> np.ndarray | None:
        """The struct's ``x`` (an exported design: in the paper's coordinates, as the Python
        controller's ``state``), or None if the struct has no ``x``."""
        if not self._n_state:
            return None
        self._lib.adrc_sil_state(self._st_p, self._x_p)
        x = np.array(self._x[:self._n_state])
        return x if self.design is None else self.design.kind.paper_state(x)

    def total_disturbance(self, x_hat: np.ndarray, r_n: np.ndarray | None) -> np.ndarray:
        """The estimate of f per sample (an exported design only; see
        :meth:`adrc_mj.OutputADRC.total_disturbance`)."""
        if self.design is None:
            raise ValueError("total_disturbance needs the design of an exported header")
        return self.design.kind.total_disturbance(np.asarray(x_hat)[:, -1], r_n)

    def config(self) -> dict[str, Any]:
        """Plain-data description: the C source, name, precision and the design if known."""
        return {"controller": "CController", "label": self.label, "source": self.source,
                "name": self.name, "precision": self.precision, "ts": self.ts,
                "ref_derivatives": self.ref_derivatives, "u_min": self.u_min,
                "u_max": self.u_max,
                "design": None if self.design is None else self.design.config()}


class OneSampleDelay:
    """A controller whose u is applied one sample late, as on a board that computes during
    the period: ``u_applied[k] = u[k-1]``, ``u_applied[0] = u0``.

    The wrapped controller is not told: its observer assumes its u[k] acts over period k
    (that is the cost of the delay being measured). Every other member is the wrapped one's.
    """

    def __init__(self, controller: Controller, u0: float = 0.0) -> None:
        self.controller, self.u0 = controller, real("u0", u0)
        self._pending = self.u0
        self.label = f"{getattr(controller, 'label', type(controller).__name__)} (+1 sample)"

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["controller"], name)

    def reset(self, y0: float = 0.0) -> None:
        """Reset the wrapped controller; the first applied u is ``u0``."""
        self.controller.reset(y0)
        self._pending = self.u0

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        """The u computed at the previous sample; this sample's is held for the next."""
        u, self._pending = self._pending, self.controller.step(r, y, rd)
        return u

    def config(self) -> dict[str, Any]:
        """The wrapped controller's description with ``computational_delay_samples``: 1."""
        return {**self.controller.config(), "label": self.label,
                "computational_delay_samples": 1}


def load_c(path: PathArg, *, name: str | None = None, ts: float | None = None,
           delay: bool = False, u_min: float = -math.inf, u_max: float = math.inf,
           label: str | None = None, compiler: str | None = None,
           cache: PathArg | None = None) -> CController | OneSampleDelay:
    """Build and load a C controller with the exporter's ABI (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        A folder with ``NAME.h`` and the ``.c`` files to compile (all of them), or the header.
    name : str, optional
        ``NAME`` when the folder holds several headers.
    ts : float, optional
        Sample time (s); needed when the header defines no ``NAME_TS``, else checked equal.
    delay : bool
        Apply u one sample late (:class:`OneSampleDelay`), as on a board.
    u_min, u_max : float
        The limits reported by a hand-written controller (an exported one reports its own).
    label : str, optional
        Run name (default ``C:<case label>`` or ``C:NAME``).
    compiler : str, optional
        The C compiler (default ``$CC``, else ``cc``); flags :data:`CFLAGS`.
    cache : str or path-like, optional
        Folder of built libraries (default :func:`cache_dir`).

    Returns
    -------
    CController or OneSampleDelay

    Raises
    ------
    ValueError
        A missing path, a header without the ABI, sources that do not compile, a bad ts.
    """
    header, sources = _sources(path, name)
    abi = _Abi(header)
    lib = build_library(abi, sources, compiler=compiler, cache=cache)
    ctrl = CController(abi, lib, ts=ts, u_min=limit("u_min", u_min), u_max=limit("u_max", u_max),
                       label=label)
    if not isinstance(delay, bool):
        raise ValueError(f"delay must be True or False, got {delay!r}")
    return OneSampleDelay(ctrl) if delay else ctrl
