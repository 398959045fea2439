# The two commands of the README: `make demo` and `make test`. Each installs the system GL
# libraries it lacks (as root) or prints the command, then builds .venv from the lock (uv.lock)
# with uv, itself pinned by hash in tools/uv.txt and kept in .tools/.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
TOOLS := .tools
UV := $(TOOLS)/bin/uv
LATEST := .venv-latest
# the machine's Python, never one that uv would download; .venv, not whatever VIRTUAL_ENV names
export UV_PYTHON_DOWNLOADS := never
export UV_PROJECT_ENVIRONMENT := $(CURDIR)/$(VENV)
unexport VIRTUAL_ENV

.PHONY: venv demo test lint lock-check typecheck pytest bytecode bench bench-report clean \
	system-deps lock test-latest fresh-clone

$(UV): tools/uv.txt
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
		{ echo "quadprobe needs Python 3.11 or newer; run make with PYTHON=python3.11 (or newer)"; exit 1; }
	@PYTHON=$(PYTHON) bash tools/system-deps.sh
	@rm -rf $(TOOLS) && $(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/python -m pip install --quiet --disable-pip-version-check --require-hashes \
		-r tools/uv.txt
	@touch $(UV)

# exactly the locked set, every time (a no-op takes milliseconds): --locked refuses a lock that
# no longer matches pyproject.toml, and sync removes or replaces whatever else was installed
venv: $(UV)
	@PYTHON=$(PYTHON) bash tools/system-deps.sh
	$(UV) sync --quiet --locked --extra test --python $(PYTHON)

# what the checks below run in: the locked .venv, or (make test-latest) the environment it built
VENV_READY := venv

system-deps:
	@bash tools/system-deps.sh

demo: bytecode
	$(BIN)/quadprobe demo --out demo-output

# fails when pyproject.toml's dependencies and uv.lock disagree (`make lock` refreshes the lock)
lock-check: $(UV)
	$(UV) lock --check --quiet --python $(PYTHON)

lint: $(VENV_READY)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(VENV_READY)
	@rm -rf .typecheck && mkdir .typecheck
	@cp -rs "$(CURDIR)/app" .typecheck/quadprobe && cp -rs "$(CURDIR)/stimuli" .typecheck/quadprobe/stimuli
	cd .typecheck && set -o pipefail && ../$(BIN)/mypy --config-file ../pyproject.toml -p quadprobe \
		| sed -e 's|^quadprobe/stimuli/|stimuli/|' -e 's|^quadprobe/|app/|'

# Python's bytecode cache for the project's own modules, as pip writes it for an installed
# package: an editable install gets none, and with PYTHONDONTWRITEBYTECODE set (as on some CI
# machines) every process, each test's child process too, would compile them again. Only files
# changed since their last compile are compiled; a stale cache is never used.
bytecode: $(VENV_READY)
	@$(BIN)/python -m compileall -q -j 0 app stimuli > /dev/null

# the 20 slowest tests listed at the end: the suite's time budget (docs/design.md section 13)
pytest: bytecode
	$(BIN)/python -m pytest --durations=20

test: lock-check lint typecheck pytest

# the lock moved to the newest versions that pyproject.toml's ranges allow
lock: $(UV)
	$(UV) lock --upgrade --python $(PYTHON)

# the whole suite in a throwaway environment of the newest allowed versions, not the lock's: the
# next drift (a new mypy, NumPy's stubs, a pandas release), seen by a developer before a user
test-latest: $(UV)
	rm -rf $(LATEST)
	$(UV) venv --quiet --python $(PYTHON) $(LATEST)
	$(UV) pip install --quiet --refresh --python $(LATEST)/bin/python -e '.[test]'
	$(UV) pip list --quiet --python $(LATEST)/bin/python > $(LATEST)/versions.txt
	$(LATEST)/bin/python tools/lock_drift.py
	QUADPROBE_UNLOCKED_ENV=1 $(MAKE) --no-print-directory VENV=$(LATEST) VENV_READY= lint typecheck pytest
	@echo "test-latest: passed with the versions in $(LATEST)/versions.txt"

# a clone of the committed tree in a temporary folder, set up from the lock with no cache, and
# `make demo` run there; prints how long each step took
fresh-clone:
	bash tools/fresh-clone.sh

bench: bytecode
	$(BIN)/quadprobe bench --out bench-output --study all

# the README's "Accuracy and speed" tables and plots, regenerated on this machine
bench-report: bytecode
	$(BIN)/quadprobe bench --out docs/bench/llvmpipe --update-readme README.md

clean:
	rm -rf $(VENV) $(LATEST) $(TOOLS) demo-output bench-output .pytest_cache .mypy_cache .ruff_cache
