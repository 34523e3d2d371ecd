# physhsi: one-command set-up, test, lint, demo and benchmarks.
# Every target is idempotent: the venv is rebuilt only when pyproject.toml changes.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup system-deps test pytest lint format demo bench clean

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
	$(BIN)/mypy $(wildcard physhsi learner actors) $(wildcard bench/*.py)

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

demo: setup system-deps
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} bash deploy/demo.sh

bench: setup
	MUJOCO_GL=$${MUJOCO_GL:-osmesa} bash bench/run_all.sh

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
