# Two commands for a fresh machine (see README): `make demo` and `make test`.
# Each creates the virtual environment .venv and installs the project into it first.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

.PHONY: demo test paper bench
demo: $(STAMP)
	$(VENV)/bin/adrc-mj compare

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

paper: $(STAMP)
	$(VENV)/bin/adrc-mj paper --out out/paper

bench: $(STAMP)
	$(VENV)/bin/python -m pip install --quiet -e ".[test,bench]"
	$(VENV)/bin/python scripts/benchmark.py
