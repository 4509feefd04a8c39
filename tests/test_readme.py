"""Every Python snippet of the README runs as written (each in a fresh namespace and an
empty working folder), prints what the README says it does, and its two commands are the
Makefile's."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_python_snippets():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_snippet_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace = {}
    exec(compile(BLOCKS[index], f"{README}:snippet {index}", "exec"), namespace)
    out = capsys.readouterr().out
    assert out.strip(), "a README snippet should show its result"
    if "OutputADRC(2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=ts, ref_derivatives=2)" in BLOCKS[index]:
        assert "oADRC-A" in out and "oADRC-B" in out and "eADRC" in out
    if "transfer_functions(2, 1.0, 3.0, 8.0)" in BLOCKS[index]:
        # paper Table 3 (n = 2): G_FB's denominator s^3 + (k2 + l1) s^2 + (k1 + k2 l1 + l2) s
        # with k = (w^2, 2w), observer (s + k_eso w)^3
        w, wo = 3.0, 24.0
        k1, k2, l1, l2 = w * w, 2 * w, 3 * wo, 3 * wo ** 2
        den = namespace["tfs"].fb.den[0][0]
        np.testing.assert_allclose(den, [1, k2 + l1, k1 + k2 * l1 + l2, 0], rtol=1e-12)
        assert namespace["m"].stable and "stable: True" in out
    if "read_results" in BLOCKS[index]:
        table = namespace["table"]
        assert list(table["plant.gain_ratio"]) == [0.5, 1.0, 2.0]
        assert set(table["status"]) == {"ok"}


def test_ci_runs_the_readme_test_command():
    ci = (README.parent / ".ci" / "run").read_text().splitlines()
    commands = [c for c in ci if c and not c.startswith(("#", "set "))]
    assert commands == ["make test"]
    assert "make test" in README.read_text() and "make demo" in README.read_text()


def github_anchor(heading):
    """GitHub's anchor of a Markdown heading: lower case, punctuation but ``-`` and ``_``
    dropped, spaces as ``-``."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_contents_list_every_section_with_a_working_link():
    text = README.read_text()
    contents = text.split("## Contents\n", 1)[1].split("\n## ", 1)[0]
    links = re.findall(r"^ *- \[(.+?)\]\(#(.+?)\)$", contents, flags=re.M)
    headings = [h for h in re.findall(r"^##+ (.+)$", text, flags=re.M) if h != "Contents"]
    assert [title for title, _ in links] == headings, "update the Contents list of README.md"
    assert [anchor for _, anchor in links] == [github_anchor(h) for h in headings]


def test_every_image_of_the_readme_is_on_the_docs_site_too():
    """The site's index is the README as it is: each image it links (a path in the
    repository) must also resolve below docs/, or `make docs` fails in strict mode."""
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1]
    text = (root / "README.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", text)
    assert images  # the README shows figures
    for image in images:
        assert (root / image).is_file(), image
        assert (root / "docs" / image).resolve() == (root / image).resolve(), image


DOCS = sorted((README.parent / "docs").glob("*.md"))
DOC_BLOCKS = [(page.name, block) for page in DOCS
              for block in re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)]


@pytest.mark.parametrize("page,block", DOC_BLOCKS, ids=[p for p, _ in DOC_BLOCKS])
def test_docs_snippet_runs(page, block, tmp_path, monkeypatch, capsys):
    """The docs site's snippets (getting started) run as written, like the README's."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {}
    exec(compile(block, f"docs/{page}", "exec"), namespace)
    assert capsys.readouterr().out.strip(), "a docs snippet should show its result"
    if "traj.to_pandas()" in block:  # 5 s at 1 ms: samples 0..5000
        assert len(namespace["df"]) == 5001 and namespace["df"].attrs["units"]
