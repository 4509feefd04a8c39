# Two commands for a fresh machine (see README): `make demo` and `make test`.
# Each creates the virtual environment .venv and installs the project into it first, with the
# exact dependency versions of constraints.txt (tested on Python 3.11).
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
PIP_INSTALL = -m pip install --quiet --disable-pip-version-check
# mkdocs-material's banner about its successor is no build message
export NO_MKDOCS_2_WARNING = 1

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python $(PIP_INSTALL) -c constraints.txt --upgrade pip
	$(VENV)/bin/python $(PIP_INSTALL) -c constraints.txt -e ".[test,distributed,identify,docs]"
	touch $(STAMP)

.PHONY: demo test test-latest paper bench docs rl-train rl-test
demo: $(STAMP)
	$(VENV)/bin/adrc-mj compare

# the docs are built before pytest, so that the test runner's summary stays the last line
test: $(STAMP)
	$(VENV)/bin/python -m mypy
	$(VENV)/bin/python -m mkdocs build --strict --quiet --site-dir .site
	$(VENV)/bin/python -m pytest -q

# the documentation site into site/ (mkdocs, warnings as errors); `mkdocs serve` to browse it
docs: $(STAMP)
	$(VENV)/bin/python -m mkdocs build --strict --site-dir site

# Not part of CI: the suite against the newest releases that pyproject.toml allows.
test-latest:
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python $(PIP_INSTALL) --upgrade pip
	.venv-latest/bin/python $(PIP_INSTALL) --upgrade -e ".[test,distributed,docs]"
	.venv-latest/bin/python -m mypy
	.venv-latest/bin/python -m pytest -q -p no:cacheprovider

paper: $(STAMP)
	$(VENV)/bin/adrc-mj paper --out out/paper

bench: $(STAMP)
	$(VENV)/bin/python $(PIP_INSTALL) -c constraints.txt -e ".[test,distributed,bench]"
	$(VENV)/bin/python scripts/benchmark.py
	$(VENV)/bin/python scripts/benchmark_batch.py
	$(VENV)/bin/python scripts/benchmark_batch_mujoco.py
	$(VENV)/bin/python scripts/benchmark_sweep.py
	$(VENV)/bin/python scripts/benchmark_tune.py
	$(VENV)/bin/python scripts/benchmark_compare.py

# Not part of `make test`: the rl extra (stable-baselines3, torch) and the SAC training, which
# overwrites scripts/sac_two_mass.npz and its curve (29 min of wall time at most).
RL_STAMP := $(VENV)/.installed-rl
$(RL_STAMP): $(STAMP)
	$(VENV)/bin/python $(PIP_INSTALL) -c constraints.txt -e ".[test,distributed,rl]"
	touch $(RL_STAMP)

rl-train: $(RL_STAMP)
	nice -n 10 $(VENV)/bin/python scripts/train_sac.py --minutes 29

rl-test: $(RL_STAMP)
	$(VENV)/bin/python -m pytest -q tests_rl
