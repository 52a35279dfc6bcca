# Every target sets itself up: a local virtual environment, the Rust extension built into it.
# `make demo` runs the main job, `make test` every test (Rust and Python), `make bench` the benchmarks.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
export VIRTUAL_ENV := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(HOME)/.cargo/bin:$(PATH)
DEMO_OUT ?= demo-out
BENCH_OUT ?= bench-out

# `make lint`: ruff (check + format) on the Python, rustfmt and clippy (warnings are errors) on the Rust.
.PHONY: venv build demo lint test test-rust test-python test-firmware-toolchain test-fast bench clean

$(VENV)/.deps: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "maturin>=1.7,<2"
	touch $@

venv: $(VENV)/.deps

# Cargo decides what to rebuild; maturin also installs the dependencies and dev extras.
build: venv
	$(VENV)/bin/maturin develop --release --extras dev --quiet

# The device side (emulated device -> recorder -> process -> figures and reports), then the
# monitoring service (server + gateways + a fall reaching the clinician's socket + web app).
demo: build
	$(VENV)/bin/kinetrack demo -o $(DEMO_OUT)
	rm -rf $(DEMO_OUT)-serve
	$(VENV)/bin/kinetrack demo-serve -o $(DEMO_OUT)-serve

test: lint test-rust test-firmware-toolchain test-engines test-python

lint: build
	$(VENV)/bin/ruff check python tests scripts
	$(VENV)/bin/ruff format --check python tests scripts
	@command -v cargo-clippy >/dev/null || rustup component add clippy rustfmt
	cargo fmt --all --check
	cargo clippy --all-targets -- -D warnings

# The firmware tests need arm-none-eabi-gcc, newlib and qemu-system-arm; install them where we
# can (root + apt-get), otherwise those tests skip with a message saying so.
test-firmware-toolchain:
	-@sh scripts/install-firmware-toolchain.sh || echo "firmware toolchain not installed: the QEMU tests will be skipped"

# PostgreSQL and nats-server for the storage / scale-out tests (they skip, naming what is missing).
test-engines:
	-@sh scripts/install-engines.sh || echo "engines not installed: the PostgreSQL / NATS tests will be skipped"

test-rust:
	cargo test -p kinetrack-core --release

test-python: build
	-@sh scripts/install-browser.sh || echo "chromium not installed: the web app's browser tests will be skipped"
	$(PY) -m pytest

test-fast: build
	cargo test -p kinetrack-core --release
	$(PY) -m pytest -m "not slow"

bench: build
	$(VENV)/bin/kinetrack bench core --out $(BENCH_OUT)/core.json

clean:
	rm -rf $(VENV) target $(DEMO_OUT) $(DEMO_OUT)-serve $(BENCH_OUT)
