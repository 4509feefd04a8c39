"""mkdocs hook: the command line page gets every subcommand's ``--help`` from the parser."""

from __future__ import annotations

import contextlib
import io
from typing import Any

MARKER = "<!-- adrc-mj help -->"


def _help(argv: list[str]) -> str:
    from adrc_mj import cli

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        cli.main([*argv, "--help"])
    return out.getvalue()


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    """Replace :data:`MARKER` with the help of ``adrc-mj`` and of each subcommand."""
    if MARKER not in markdown:
        return markdown
    import argparse

    from adrc_mj import cli

    [sub] = [a for a in cli.build_parser()._actions
             if isinstance(a, argparse._SubParsersAction)]
    commands = list(sub.choices)
    sections = [f"## adrc-mj\n\n```text\n{_help([])}```"]
    sections += [f"## adrc-mj {name}\n\n```text\n{_help([name])}```" for name in commands]
    return markdown.replace(MARKER, "\n\n".join(sections))
