# Two entry points, each installing what it needs into .venv:
#   make test  - the whole test suite (unit tests, doctests, slow Monte Carlo, notebooks under nbval)
#   make book  - execute every notebook of book/ with papermill; tables and figures under build/
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

export MPLBACKEND := Agg
# One BLAS thread per process: the arrays are small and batched, and threaded
# OpenBLAS on a busy machine made batched expm ~20x and lstsq ~30x slower; the
# suite runs on every core instead (pytest-xdist, one notebook or test module
# per worker: nbval needs a notebook's cells in order, in one kernel).
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: test book install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n auto --dist loadscope --doctest-modules sidlib tests --nbval-lax --nbval-current-env --nbval-sanitize-with book/nbval_sanitize.cfg book

book: $(STAMP)
	$(VENV)/bin/sidlib book --out build

clean:
	rm -rf build .pytest_cache
