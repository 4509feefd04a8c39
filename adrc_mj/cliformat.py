"""Conventions shared by every ``adrc-mj`` subcommand: the help formatter, ``--quiet``,
``--version`` (standard library only, so that ``adrc-mj --help`` stays quick)."""

from __future__ import annotations

import argparse
import importlib.metadata
import textwrap

__all__ = ["HelpFormatter", "add_quiet", "package_version"]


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


def package_version() -> str:
    """The installed distribution's version (package metadata), ``0+unknown`` when the
    package runs from a source tree that was never installed."""
    try:
        return importlib.metadata.version("adrc-mj")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"
