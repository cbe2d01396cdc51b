# Every target creates the virtual environment when it is missing (or when pyproject.toml changed).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# One BLAS thread: the tests and benchmarks measure our code, not the thread pool.
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: demo test test-slow test-all bench lint docs clean

$(STAMP): pyproject.toml setup.py butterfly_mj/mujoco/_native.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/butterfly-mj demo

lint: $(STAMP)
	$(BIN)/ruff check butterfly_mj controllers tests benchmarks examples docs
	$(BIN)/ruff format --check butterfly_mj controllers tests benchmarks examples docs

# The fast suite (and the doctests), under 10 minutes on 2 cores; one process per core.
test: $(STAMP) lint
	$(BIN)/python -m pytest -q -n auto

# The long physics checks only (validate-mujoco, crossval, ROA, the rendered camera, ...), one
# process per core (pytest-xdist; each check is one long test, so work stealing balances them).
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow -n auto --dist worksteal

test-all: test test-slow

# The documentation site, warnings as errors (the gallery's scripts run), then its internal links.
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	MPLBACKEND=Agg $(BIN)/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	$(BIN)/python docs/check_links.py docs/_build/html

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info docs/_build docs/generated docs/auto_examples
