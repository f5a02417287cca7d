#!/usr/bin/env bash
# The built wheel on its own: a fresh venv, the wheel and its dependencies
# from PyPI, no Rust toolchain on the PATH, run from outside the source tree:
# `metronet --version`, `metronet demo` and the command-line tests.
#   tools/wheel_test.sh dist/metronet-*.whl
set -euo pipefail
wheel="$(realpath "$1")"
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip install --quiet "$wheel[test]"
cp -r "$repo/tests" "$repo/Cargo.toml" "$work/"
cd "$work"
export PATH="$work/venv/bin:/usr/bin:/bin"
unset CARGO_HOME RUSTUP_HOME
if command -v cargo >/dev/null || command -v rustc >/dev/null; then
  echo "wheel test: a Rust toolchain is on the PATH" >&2
  exit 1
fi
where="$(python -c 'import metronet; print(metronet.__file__)')"
case "$where" in
  "$work/venv/"*) ;;
  *) echo "wheel test: metronet imported from $where, not the wheel" >&2; exit 1 ;;
esac
metronet --version
metronet demo demo >/dev/null
test -s demo/rocket-sled-results.xlsx
python -m pytest tests/test_cli.py tests/test_release.py -q -p no:cacheprovider
echo "wheel test: $(basename "$wheel") installed and ran without Rust"
