# Two commands do all the set-up: `make run` (the main job) and `make test` (the test suite's fast
# tier; `make test-all` runs every test, the slow and cluster tiers included).
# Both create .venv and install what is needed; they are idempotent and quick when nothing changed.
#
# Dependencies are locked: requirements.lock pins every package (with its hashes) that
# pyproject.toml needs, so a fresh machine installs today's versions. Three pins live here
# instead: uv (the installer, bootstrapped into .venv with pip), torch (a CPU build that may lie
# only on this machine's disk; its own dependencies are in the lock) and robomimic (see
# ROBOMIMIC_PIN). `make lock` refreshes the lock.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
UV     := scripts/uv.sh
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock
UV_PIN    := uv==0.13.15
TORCH_PIN := torch==2.13.0
# robomimic (reads the robomimic export back in the tests): installed with --no-deps, since its
# own dependencies need egl_probe, which often fails to build; what its reader needs (h5py, tqdm,
# termcolor, psutil, torch) is in the lock. It is installed after `pip check` (and taken out
# before it, where an earlier install left it), which would list the ones left out.
ROBOMIMIC_PIN := robomimic==0.3.0

.PHONY: run test test-all docs docs-data lock bootstrap system bench slurm-start slurm-stop clean

# uv in .venv (from the package registry, at UV_PIN)
bootstrap:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check $(UV_PIN)

$(STAMP): $(LOCK) pyproject.toml Makefile
	$(MAKE) --no-print-directory bootstrap
	$(UV) pip install --quiet --python $(PY) --require-hashes --no-deps -r $(LOCK)
	$(UV) pip install --quiet --python $(PY) $(TORCH_PIN)
	$(UV) pip install --quiet --python $(PY) --no-deps --no-build-isolation -e .
	$(UV) pip uninstall --quiet --python $(PY) robomimic
	$(UV) pip check --python $(PY)
	$(UV) pip install --quiet --python $(PY) --no-deps $(ROBOMIMIC_PIN)
	touch $(STAMP)

# Re-resolve pyproject.toml's dependencies at today's versions into requirements.lock.
lock: bootstrap
	scripts/lock.sh $(TORCH_PIN) $(LOCK)

# System packages: a Mesa with Vulkan lavapipe >= 24.3, so that SAPIEN renders on the CPU.
system: $(STAMP)
	scripts/setup_system.sh

run: system
	$(PY) -m skillprior.apps.pipeline

# The suite runs in WORKERS pytest-xdist processes (default: the cores this process may use), a
# test file per worker at a time (module fixtures are built once); the 25 slowest are listed.
# `make test`: the fast tier (no `slow`, no `cluster` test). `make test-all`: every test; the
# `cluster` tests start a single-node SLURM themselves (scripts/slurm_local.sh) and stop it.
WORKERS ?= $(shell nproc 2>/dev/null || echo 1)
PYTEST  := $(PY) -m pytest -n $(WORKERS) --dist loadfile --durations=25

test: system
	$(PY) -m ruff check skillprior tests scripts examples
	$(PYTEST) -m "not slow and not cluster"

test-all: system
	$(PY) -m ruff check skillprior tests scripts examples
	$(PYTEST)

# A single-node SLURM on this machine, for trying hydra/launcher=submitit_slurm by hand.
slurm-start:
	scripts/slurm_local.sh start

slurm-stop:
	scripts/slurm_local.sh stop

# The documentation site into site/ (mkdocs.yml; a warning fails the build).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

# Every generated table and timing of README.md and docs/ rewritten from the committed run
# artefacts under docs/runs/ (each script's DOC_BLOCKS; `--check` changes nothing, fails on drift).
docs-data: $(STAMP)
	$(PY) scripts/docs_blocks.py

bench: $(STAMP)
	$(PY) scripts/bench_ssvs.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache site
