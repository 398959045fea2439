# The two commands of the README: `make demo` and `make test`. Each creates .venv, installs the
# project into it, and installs missing system GL libraries (as root) or prints the command.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck pytest bytecode bench bench-report clean system-deps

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

demo: bytecode
	$(BIN)/quadprobe demo --out demo-output

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	@rm -rf .typecheck && mkdir .typecheck
	@cp -rs "$(CURDIR)/app" .typecheck/quadprobe && cp -rs "$(CURDIR)/stimuli" .typecheck/quadprobe/stimuli
	cd .typecheck && set -o pipefail && ../$(BIN)/mypy --config-file ../pyproject.toml -p quadprobe \
		| sed -e 's|^quadprobe/stimuli/|stimuli/|' -e 's|^quadprobe/|app/|'

# Python's bytecode cache for the project's own modules, as pip writes it for an installed
# package: an editable install gets none, and with PYTHONDONTWRITEBYTECODE set (as on some CI
# machines) every process, each test's child process too, would compile them again. Only files
# changed since their last compile are compiled; a stale cache is never used.
bytecode: $(STAMP)
	@$(BIN)/python -m compileall -q -j 0 app stimuli > /dev/null

pytest: bytecode
	$(BIN)/python -m pytest

test: lint typecheck pytest

bench: bytecode
	$(BIN)/quadprobe bench --out bench-output --study all

# the README's "Accuracy and speed" tables and plots, regenerated on this machine
bench-report: bytecode
	$(BIN)/quadprobe bench --out docs/bench/llvmpipe --update-readme README.md

clean:
	rm -rf $(VENV) demo-output bench-output .pytest_cache .mypy_cache .ruff_cache
