# Two entry points for a fresh machine: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test test-slow bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e ".[test,notebooks]"
	touch $@ $(VENV)/.installed-run

run: $(VENV)/.installed-run
	$(BIN)/python -m experiments.tilt_sweep --quick --jobs auto

# The suite is dominated by single-threaded XLA compilation, so two pytest workers (one file
# each at a time: module fixtures are built once) use both cores; files are handed out in
# collection order, longest first (tests/conftest.py).  TEST_WORKERS=0 runs serially.
TEST_WORKERS ?= 2

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest -q $(if $(filter-out 0,$(TEST_WORKERS)),-n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder)

# the checks too slow for CI (gradients of robots I, II, IV, the quick study, ...)
test-slow: $(VENV)/.installed-test
	RUN_SLOW=1 $(BIN)/python -m pytest -q -m slow

bench: $(VENV)/.installed-run
	$(BIN)/python -m experiments.bench

clean:
	rm -rf $(VENV) build *.egg-info
