# physhsi: one-command set-up, test, lint, demo and benchmarks.
# Every target is idempotent: the venv is rebuilt only when pyproject.toml changes.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup system-deps test pytest lint format demo bench bench-rllib clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	set -o pipefail; $(BIN)/pip install --quiet --disable-pip-version-check -e '.[dev]' --config-settings editable_mode=compat 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	@touch $(STAMP)

setup: $(STAMP)

system-deps:
	@bash deploy/install-system-deps.sh

## Lint, then the whole test suite (slow tests included). This is what CI runs.
test: setup system-deps lint pytest

pytest: setup
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(BIN)/python -m pytest $(PYTEST_ARGS)

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy $(wildcard physhsi learner actors transport launch) $(wildcard bench/*.py)

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

demo: setup system-deps
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} bash deploy/demo.sh

bench: setup
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} bash bench/run_all.sh

## RLlib comparison: a separate venv, because ray[rllib] 2.58 pins gymnasium 1.2.2 (ours: 1.3.0). physhsi goes in
## with --no-deps plus only what its envs import; rebuilt only when pyproject.toml changes.
RLLIB_VENV := .venv-rllib
RLLIB_STAMP := $(RLLIB_VENV)/.installed

$(RLLIB_STAMP): pyproject.toml
	@test -x $(RLLIB_VENV)/bin/python || $(PYTHON) -m venv $(RLLIB_VENV)
	set -o pipefail; $(RLLIB_VENV)/bin/pip install --quiet --disable-pip-version-check 'ray[rllib]==2.58.0' torch==2.13.0 mujoco==3.14.0 trimesh==5.1.0 numpy==2.4.6 scipy==1.17.1 PyYAML==6.0.4 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	set -o pipefail; $(RLLIB_VENV)/bin/pip install --quiet --disable-pip-version-check --no-deps -e . --config-settings editable_mode=compat 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	@touch $(RLLIB_STAMP)

bench-rllib: setup $(RLLIB_STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(BIN)/python bench/rllib_compare.py $(BENCH_ARGS)

## PPO correctness check against stable-baselines3 on Hopper-v5 (bench/ppo_vs_sb3.py, ~35 min at its defaults).
## The optional `sb3` extra goes in with --no-deps, so it cannot move torch / gymnasium / numpy; its one other
## dependency, cloudpickle, comes with ray. The pin is read from pyproject.toml.
.PHONY: bench-sb3
bench-sb3: setup
	@$(BIN)/python -c 'import stable_baselines3' 2>/dev/null || $(BIN)/pip install --quiet --disable-pip-version-check --no-deps "$$(grep -o 'stable-baselines3==[0-9.]*' pyproject.toml)"
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} $(BIN)/python bench/ppo_vs_sb3.py $(BENCH_ARGS)

clean:
	rm -rf $(VENV) $(RLLIB_VENV) .pytest_cache .mypy_cache .ruff_cache
