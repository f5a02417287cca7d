# Every command of the project. CI (.ci/run) and the README call these targets.
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3

.PHONY: install wheel wheel-test sdist sdist-test demo lint test test-rust test-python bench clean

# The wheel's platform: manylinux2014 (glibc 2.17), linked by zig (ziglang
# from PyPI) against that glibc's symbols, so it loads on RHEL 7 and later.
MANYLINUX ?= manylinux2014
TARGET ?= x86_64-unknown-linux-gnu
ARCH := $(firstword $(subst -, ,$(TARGET)))
BUILD_TOOLS := "maturin>=1.16,<2" "ziglang>=0.13" "auditwheel>=6"

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# The manylinux wheel in dist/, checked by auditwheel (TARGET=aarch64-unknown-linux-gnu
# for ARM, with `rustup target add` first).
wheel: $(PY)
	$(PY) -m pip install --quiet $(BUILD_TOOLS)
	rm -f dist/metronet-*$(ARCH).whl
	PATH="$(abspath $(VENV))/bin:$$PATH" maturin build --quiet --release --zig --compatibility $(MANYLINUX) --target $(TARGET) --out dist
	$(VENV)/bin/auditwheel show dist/metronet-*$(ARCH).whl | tee dist/auditwheel-$(ARCH).txt
	@grep -q '"manylinux_2_17_$(ARCH)"' dist/auditwheel-$(ARCH).txt || \
	  { echo "make wheel: auditwheel does not find the wheel manylinux_2_17_$(ARCH)"; exit 1; }

# metronet from that wheel, with its test and CAD extras: the tests run
# against what users install.
install: wheel
	$(PY) -m pip install --quiet --force-reinstall --no-deps dist/metronet-*x86_64.whl
	$(PY) -m pip install --quiet "$$(ls dist/metronet-*x86_64.whl)[test,cad]"

# The wheel in a fresh venv with no Rust toolchain on the PATH.
wheel-test: wheel
	tools/wheel_test.sh dist/metronet-*x86_64.whl

# The source distribution, built into a wheel in a fresh venv (Rust needed).
sdist: $(PY)
	$(PY) -m pip install --quiet $(BUILD_TOOLS)
	rm -f dist/metronet-*.tar.gz
	$(VENV)/bin/maturin sdist --out dist

sdist-test: sdist
	tools/sdist_test.sh dist/metronet-*.tar.gz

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
	$(PY) bench/ceres_bench.py
	$(PY) bench/pose_bench.py
	$(PY) bench/excel_bench.py
	$(PY) bench/import_bench.py
	$(PY) bench/quality_bench.py
	$(PY) bench/cad_bench.py
	$(PY) bench/scale_bench.py
	$(PY) bench/studies_bench.py

clean:
	rm -rf $(VENV) target bench/out dist
