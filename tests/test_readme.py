"""The README's API example runs as written, and its two commands are the Makefile's."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_api_example_runs(capsys):
    blocks = _python_blocks()
    assert blocks
    for block in blocks:
        exec(compile(block, str(README), "exec"), {})
    out = capsys.readouterr().out
    assert "oADRC-A" in out and "oADRC-B" in out and "eADRC" in out


def test_ci_runs_the_readme_test_command():
    ci = (README.parent / ".ci" / "run").read_text().splitlines()
    commands = [c for c in ci if c and not c.startswith(("#", "set "))]
    assert commands == ["make test"]
    assert "make test" in README.read_text() and "make demo" in README.read_text()
