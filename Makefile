# The two commands of the README: `make demo` and `make test`. Each creates .venv, installs the
# project into it, and installs missing system GL libraries (as root) or prints the command.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck pytest bench bench-report clean system-deps

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
		{ echo "quadprobe needs Python 3.11 or newer; run make with PYTHON=python3.11 (or newer)"; exit 1; }
	@PYTHON=$(PYTHON) bash tools/system-deps.sh
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

system-deps:
	@bash tools/system-deps.sh

demo: $(STAMP)
	$(BIN)/quadprobe demo --out demo-output

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	@rm -rf .typecheck && mkdir .typecheck
	@cp -rs "$(CURDIR)/app" .typecheck/quadprobe && cp -rs "$(CURDIR)/stimuli" .typecheck/quadprobe/stimuli
	cd .typecheck && set -o pipefail && ../$(BIN)/mypy --config-file ../pyproject.toml -p quadprobe \
		| sed -e 's|^quadprobe/stimuli/|stimuli/|' -e 's|^quadprobe/|app/|'

pytest: $(STAMP)
	$(BIN)/python -m pytest

test: lint typecheck pytest

bench: $(STAMP)
	$(BIN)/quadprobe bench --out bench-output --study all

# the README's "Accuracy and speed" tables and plots, regenerated on this machine
bench-report: $(STAMP)
	$(BIN)/quadprobe bench --out docs/bench/llvmpipe --update-readme README.md

clean:
	rm -rf $(VENV) demo-output bench-output .pytest_cache .mypy_cache .ruff_cache
