# Quick start: `make demo` and `make test`. Each creates .venv when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint eval bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# torch first: 2.13.0 is the CPU build; a later torch>=2.3 is then already satisfied
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/gcs demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# The long evaluations (not in CI): the fuzzy-neural controller against its targets
# (docs/RESULTS.md) and the link-latency study (resumable; runs/sweeps/latency-study).
eval: $(STAMP)
	$(VENV)/bin/gcs eval
	$(VENV)/bin/gcs sweep configs/sweeps/latency-study.yaml --out runs/sweeps/latency-study --resume
	$(VENV)/bin/gcs report runs/sweeps/latency-study

bench: $(STAMP)
	$(VENV)/bin/gcs bench plant --json
	$(VENV)/bin/gcs bench fnn --json
	$(VENV)/bin/gcs bench swarm --json

clean:
	rm -rf $(VENV) runs .pytest_cache
