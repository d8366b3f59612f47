# Two entry points (README): `make demo` runs the paper's experiment, `make test` the suite.
PYTHON ?= python3.11
VENV := .venv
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
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) -m diagrams.benchmark

clean:
	rm -rf out .pytest_cache .ruff_cache
