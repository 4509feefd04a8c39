"""LICENSE, CITATION.cff and CHANGELOG.md agree with pyproject.toml and the paper's
reference (its DOI as printed in the preprint's header)."""

import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_license_file_is_the_license_pyproject_names():
    assert PYPROJECT["license"] == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n")
    assert "Permission is hereby granted, free of charge" in text


def test_citation_names_this_version_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == PYPROJECT["version"] and cff["license"] == PYPROJECT["license"]
    assert cff["title"] and cff["message"] and cff["authors"]
    [paper] = cff["references"]
    assert paper["doi"] == "10.1007/s11768-023-00129-y"
    assert paper["journal"] == "Control Theory and Technology" and paper["year"] == 2023
    assert [a["family-names"] for a in paper["authors"]] == ["Madonski", "Herbst", "Stankovic"]


def test_changelog_starts_with_the_unreleased_changes():
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings[0].startswith("## Unreleased")
    assert any(h.startswith("## 2026-12-14") for h in headings)
