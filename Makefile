# Every target sets itself up: a local virtual environment, the Rust extension built into it.
# `make demo` runs the main job, `make test` every test (Rust and Python), `make bench` the benchmarks.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export VIRTUAL_ENV := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(HOME)/.cargo/bin:$(PATH)
DEMO_OUT ?= demo-out
BENCH_OUT ?= bench-out

.PHONY: venv build demo test test-rust test-python test-fast bench clean

$(VENV)/.deps: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "maturin>=1.7,<2"
	touch $@

venv: $(VENV)/.deps

# Cargo decides what to rebuild; maturin also installs the dependencies and dev extras.
build: venv
	$(VENV)/bin/maturin develop --release --extras dev --quiet

demo: build
	$(VENV)/bin/kinetrack demo -o $(DEMO_OUT)

test: test-rust test-python

test-rust:
	cargo test -p kinetrack-core --release

test-python: build
	$(PY) -m pytest

test-fast: build
	cargo test -p kinetrack-core --release
	$(PY) -m pytest -m "not slow"

bench: build
	$(VENV)/bin/kinetrack bench core --out $(BENCH_OUT)/core.json

clean:
	rm -rf $(VENV) target $(DEMO_OUT) $(BENCH_OUT)
