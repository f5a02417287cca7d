# Release: wheels for the platforms this project's own machine cannot build
# (Windows, macOS) beside the Linux ones and the sdist, each tested as users
# install it, then published to PyPI. Started from `maturin generate-ci
# github --platform linux windows macos --pytest` (maturin 1.16) and adapted:
# one abi3 wheel per platform (CPython 3.9 and later), no free-threaded
# builds (abi3 has none), and the tests run against the installed wheel from
# outside the source tree. How to make a release: README.md, "Releases".
name: release

on:
  push:
    tags:
      - 'v*'
  workflow_dispatch:

permissions:
  contents: read

jobs:
  linux:
    runs-on: ubuntu-22.04
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.9"
      - name: Build the wheel (manylinux2014, glibc 2.17)
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist
          manylinux: "2014"
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-linux-${{ matrix.target }}
          path: dist
      - name: Test the installed wheel
        if: ${{ matrix.target == 'x86_64' }}
        shell: bash
        run: tools/wheel_test.sh dist/*.whl

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
          architecture: x64
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-windows-x64
          path: dist
      - name: Test the installed wheel (std's trigonometry: Windows has no libmvec)
        shell: bash
        run: |
          set -e
          python -m venv "$RUNNER_TEMP/venv"
          source "$RUNNER_TEMP/venv/Scripts/activate"
          pip install "$(ls dist/*.whl)[test]"
          cp -r tests Cargo.toml "$RUNNER_TEMP/"
          cd "$RUNNER_TEMP"
          metronet --version
          metronet demo demo
          python -c "from metronet import target; assert target.trig_kernels() == 'std (scalar)'"
          python -m pytest tests/test_cli.py tests/test_release.py -q -p no:cacheprovider

  macos:
    strategy:
      matrix:
        platform:
          - runner: macos-15-intel
            target: x86_64
          - runner: macos-latest
            target: aarch64
    runs-on: ${{ matrix.platform.runner }}
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.platform.target }}
          args: --release --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-macos-${{ matrix.platform.target }}
          path: dist
      - name: Test the installed wheel (std's trigonometry: macOS has no libmvec)
        run: |
          set -e
          python -m venv "$RUNNER_TEMP/venv"
          source "$RUNNER_TEMP/venv/bin/activate"
          pip install "$(ls dist/*.whl)[test]"
          cp -r tests Cargo.toml "$RUNNER_TEMP/"
          cd "$RUNNER_TEMP"
          metronet --version
          metronet demo demo
          python -c "from metronet import target; assert target.trig_kernels() == 'std (scalar)'"
          python -m pytest tests/test_cli.py tests/test_release.py -q -p no:cacheprovider

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v6
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: wheels-sdist
          path: dist
      - name: Build and test it
        run: tools/sdist_test.sh dist/*.tar.gz

  release:
    name: Publish
    runs-on: ubuntu-latest
    if: ${{ startsWith(github.ref, 'refs/tags/') }}
    needs: [linux, windows, macos, sdist]
    permissions:
      id-token: write
      contents: write
      attestations: write
    steps:
      - uses: actions/download-artifact@v7
      - name: Attest the artifacts
        uses: actions/attest@v4
        with:
          subject-path: 'wheels-*/*'
      - uses: astral-sh/setup-uv@v7
      - name: Publish to PyPI
        run: uv publish 'wheels-*/*'
        env:
          UV_PUBLISH_TOKEN: ${{ secrets.PYPI_API_TOKEN }}
