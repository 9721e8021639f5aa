# Two commands on a fresh machine with Python 3.11 and make:
#   make run   -> creates .venv, installs, runs the main job
#   make test  -> creates .venv, installs with test extras, runs the tests
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# the installer of the dependencies (pip works too: pip install -e ".[test,cycles]", about half a minute longer)
UV_VERSION := 0.13.15
UV := $(BIN)/uv pip install --python $(BIN)/python

.PHONY: run test lint bench clean

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found; set PYTHON=python3"; exit 2; }
	@echo "== creating the virtual environment $(VENV) with $(PYTHON)"
	$(PYTHON) -m venv --without-pip $(VENV)

# uv (pinned) resolves and unpacks the dependencies in seconds where pip takes about half a minute; it is put
# into the environment by $(PYTHON)'s own pip, or, where that pip is missing or older than 22.3, by the pip that
# ensurepip gives the environment
$(BIN)/uv: $(BIN)/python
	@echo "== installing the installer uv $(UV_VERSION) into $(VENV)"
	$(PYTHON) -m pip --python $(BIN)/python install "uv==$(UV_VERSION)" || \
	  { $(BIN)/python -m ensurepip && $(BIN)/python -m pip install "uv==$(UV_VERSION)"; }

# the compiled core (src/modeshift/csrc) is built by the install: a changed C source reinstalls
CORE_SOURCES := setup.py $(wildcard src/modeshift/csrc/*.py src/modeshift/csrc/*/*.c src/modeshift/csrc/*/*.h)

$(STAMP): $(BIN)/uv pyproject.toml $(CORE_SOURCES)
	@echo "== installing modeshift and its dependencies into $(VENV), compiling its C core (the first run takes a while: see docs/testing.md)"
	$(UV) pip -e ".[test,cycles]"
	@echo "== the WLTC tables of wltp, without its old jsonschema pin (docs/cycles.md)"
	$(UV) --no-deps "wltp==0.1.2a0"
	@touch $(STAMP)

# make run leaves the environment as pip's default install does, every module's bytecode compiled, so that the
# first command after it starts as fast as the next (make test does not need it: see the test rule)
COMPILED := $(VENV)/.compiled

$(COMPILED): $(STAMP)
	@echo "== compiling the bytecode of the installed packages"
	$(BIN)/python -m compileall -q -j 0 $(VENV)/lib > /dev/null || echo "== (a few files did not compile: Python compiles what it imports)"
	@touch $(COMPILED)

run: $(COMPILED)
	@echo "== Table 1: the paper beside modeshift"
	$(BIN)/modeshift compare
	@echo "== one transition with the paper's baseline, then with the paper's MPC"
	$(BIN)/modeshift run --controller baseline
	$(BIN)/modeshift run --controller paper-mpc
	@echo "== every strategy on the benchmark suite (suite-v2, the held-out test split: 168 cases on the bench-v2 plant): writes modeshift-report/bench/"
	$(BIN)/modeshift bench --out modeshift-report/bench
	@echo "== every study of the paper's section 4: writes modeshift-report/ (open modeshift-report/index.html)"
	$(BIN)/modeshift reproduce
	@echo ""
	@echo "modeshift is installed in $(VENV). To use the command in this shell, first run"
	@echo "    . $(VENV)/bin/activate"
	@echo "then e.g. 'modeshift --help'; or call it by its path: $(VENV)/bin/modeshift --help"

# two test processes (pytest-xdist), each module's tests in one of them in order (its fixtures made once); Python
# writes the bytecode of what it imports (PYTHONDONTWRITEBYTECODE cleared), as on a user's machine, since the
# install leaves it to the first import (--no-compile: most of the dependencies' modules are never imported)
test: $(STAMP)
	PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n 2 --dist loadscope

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_core.py

clean:
	rm -rf $(VENV) build *.egg-info src/modeshift/_core.*.so
