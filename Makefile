# Every command of the project. CI (.ci/run) and the README call these targets.
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3

.PHONY: install demo lint test test-rust test-python bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Build the Rust extension and install metronet with its test and CAD extras.
install: $(PY)
	$(PY) -m pip install --quiet ".[test,cad]"

demo: install
	$(VENV)/bin/metronet demo

lint: install
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests tools bench docs
	$(PY) -m mypy.stubtest metronet._core

# The core, its vector kernels (also without libmvec: the path of every
# platform that lacks it) and its writers.
test-rust:
	cargo test -p metronet-core -p metronet-vecmath -p metronet-io
	cargo test -p metronet-vecmath --no-default-features

test-python: install
	$(PY) -m pytest tests --durations=5

test:
	@start=$$(date +%s); $(MAKE) --no-print-directory lint test-rust test-python && \
	  echo "make test: passed in $$(( $$(date +%s) - start )) s"

bench: install
	cargo run --release -q -p metronet-core --example fit_timing
	$(PY) bench/transform_bench.py
	$(PY) bench/network_bench.py
	$(PY) bench/pose_bench.py
	$(PY) bench/excel_bench.py
	$(PY) bench/quality_bench.py
	$(PY) bench/cad_bench.py

clean:
	rm -rf $(VENV) target bench/out
