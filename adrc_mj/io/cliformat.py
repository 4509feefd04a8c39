"""Conventions shared by every ``adrc-mj`` subcommand: the help formatter, ``--quiet``,
``--version`` (standard library only, so that ``adrc-mj --help`` stays quick)."""

from __future__ import annotations

import argparse
import textwrap
from collections.abc import Sequence
from typing import Any

__all__ = ["HelpFormatter", "VersionAction", "add_quiet", "as_typed", "package_version"]

#: The library's parameter names that are not an option's dest: the dests they come from
#: (the first the command has wins), and what names them (``step_times``: the times of
#: ``--steps``).
ALIASES = {"label": ("structures", "structure"), "structure": ("structures",),
           "tau": ("step_tau",), "step_times": ("steps",), "load_times": ("loads",),
           "phase_margin_deg": ("pm",), "gain_margin_db": ("gm_db",),
           "u_noise_std": ("u_noise",), "control_dt": ("ts",), "changes": ("plant_change",)}
SUFFIX = {"step_times": " times", "load_times": " times", "label": " label"}


class HelpFormatter(argparse.HelpFormatter):
    """Descriptions and epilogs wrapped by paragraph, a paragraph with an indented line kept
    as written (tables, lists); an option's default appended to its help only where one
    exists: not for None (the default is decided later, and the help says by what), a flag,
    or a help that already states its default."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = text.strip("\n").split("\n\n")
        return "\n\n".join(
            textwrap.indent(par, indent) if any(line[:1].isspace() for line in par.splitlines())
            else textwrap.fill(" ".join(par.split()), width, initial_indent=indent,
                               subsequent_indent=indent)
            for par in paragraphs)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (default is None or default is False or default is argparse.SUPPRESS
                or "default" in text or action.nargs == 0):
            return text
        return f"{text} (default: %(default)s)"


def add_quiet(p: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress report (bar or messages) on stderr; results and errors are
    still printed."""
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bar or progress messages (results and errors are still "
                   "printed); without a terminal there is no progress bar either")


class VersionAction(argparse.Action):
    """``--version``: print ``PROG VERSION`` and exit; the metadata is read only then (not
    when the parser is built: ``--help`` stays quick)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        print(f"{parser.prog} {package_version()}")
        parser.exit()


def as_typed(message: str, parser: argparse.ArgumentParser) -> str:
    """``message`` (a refusal that starts with the parameter's name, as the library's
    ValueErrors do) with that name given as the option of ``parser`` the user typed:
    ``omega_cl must be ...`` becomes ``--omega-cl must be ...``."""
    options = {a.dest: long[0] for a in parser._actions
               if (long := [o for o in a.option_strings if o.startswith("--")])}
    name, sep, rest = message.partition(" ")
    for dest in (name, *ALIASES.get(name, ())):
        if dest in options:
            return f"{options[dest]}{SUFFIX.get(name, '')}{sep}{rest}"
    return message


def package_version() -> str:
    """The installed distribution's version (package metadata), ``0+unknown`` when the
    package runs from a source tree that was never installed."""
    import importlib.metadata

    try:
        return importlib.metadata.version("adrc-mj")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"
