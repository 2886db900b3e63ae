# Quick start: `make demo` and `make test`.  Each creates .venv when it is missing and installs
# what it uses: the demo the core dependencies, the tests the [dev] extra (every extra, pytest,
# ruff), the benchmarks the [bench] extra.  Editable installs: configs/ and data/ are read where
# they are (see core/resources.py).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CORE := $(VENV)/.installed-core
DEV := $(VENV)/.installed-dev
BENCH := $(VENV)/.installed-bench
SYSDEPS := $(VENV)/.installed-sysdeps
# the plant's and the controller's kernels compiled ahead of time (core/aot.py): rebuilt when
# their sources change; a flight without them (or with stale ones) runs numba's JIT kernels
NATIVE := sitl_plant/_native.key fnn/_native.key
PLANT_NATIVE_SOURCES := core/aot.py $(addprefix sitl_plant/,kernels.py kernel_layout.py \
  tick_kernel.py tick_layout.py native_build.py)
FNN_NATIVE_SOURCES := core/aot.py core/rotations.py $(addprefix fnn/,kernels.py \
  kernel_layout.py native_build.py)
# Debian packages the tests drive (tests/test_viz.py: headless Chromium for the Rerun web viewer,
# ffmpeg for the MP4 replay, Xvfb for the replay window); root installs them, others via sudo
SYSTEM_PACKAGES := chromium ffmpeg xvfb x11-utils
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test lint eval bench clean native

$(PY):
	$(PYTHON) -m venv $(VENV)

# An editable install leaves the sources uncompiled; an interpreter run with
# PYTHONDONTWRITEBYTECODE (as here) would then compile ~100 modules in every process (~0.1 s of
# a `gcs fly`).  compileall writes the bytecode a normal first run would have cached.
COMPILE := $(PY) -m compileall -q core gcs fnn links sitl_plant

$(CORE): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e .
	$(COMPILE)
	touch $@

$(DEV): pyproject.toml | $(PY)
	# torch first: 2.13.0 is the CPU build; a later torch>=2.3 is then already satisfied
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	$(VENV)/bin/rerun analytics disable >/dev/null  # Rerun's usage statistics off
	$(COMPILE)
	touch $@ $(CORE) $(BENCH)

$(SYSDEPS): | $(PY)
	command -v chromium >/dev/null && command -v ffmpeg >/dev/null && \
	  command -v Xvfb >/dev/null && command -v xwininfo >/dev/null || \
	  { $(SUDO) apt-get update -q && \
	    $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(SYSTEM_PACKAGES); }
	touch $@

$(BENCH): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[bench]'
	$(COMPILE)
	touch $@ $(CORE)

# ~1 min: numba compiles the kernels and links them into C extensions
sitl_plant/_native.key: $(PLANT_NATIVE_SOURCES) | $(CORE)
	$(PY) -m sitl_plant.native_build

fnn/_native.key: $(FNN_NATIVE_SOURCES) | $(CORE)
	$(PY) -m fnn.native_build

native: $(NATIVE)

demo: $(CORE) $(NATIVE)
	$(VENV)/bin/gcs demo

test: $(DEV) $(SYSDEPS) $(NATIVE)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

lint: $(DEV)
	$(VENV)/bin/ruff check .

# The long evaluations (not in CI): the fuzzy-neural controller against its targets
# (docs/RESULTS.md) and the link-latency study (resumable; runs/sweeps/latency-study).
eval: $(CORE)
	$(VENV)/bin/gcs eval
	$(VENV)/bin/gcs sweep configs/sweeps/latency-study.yaml --out runs/sweeps/latency-study --resume
	$(VENV)/bin/gcs report runs/sweeps/latency-study

bench: $(BENCH) $(NATIVE)
	$(VENV)/bin/gcs bench plant --json
	$(VENV)/bin/gcs bench fnn --json
	$(VENV)/bin/gcs bench swarm --json

clean:
	rm -rf $(VENV) runs .pytest_cache build *.egg-info sitl_plant/_native.* fnn/_native.*
