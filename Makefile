# Two entry points (README): `make demo` runs the paper's experiment, `make test` the suite.
PYTHON ?= python3.11
VENV := .venv
# Test processes (pytest-xdist), a whole test file each: a file's module fixtures run once.
TEST_WORKERS ?= 2
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,notebooks,campaigns,fast]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m diagrams.run --out out --overwrite

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile

bench: $(STAMP)
	$(PY) -m diagrams.benchmark

clean:
	rm -rf out .pytest_cache .ruff_cache
