#!/usr/bin/env bash
# The source distribution on its own: unpacked, it holds the tests and
# templates; installed with pip into a fresh venv it builds (Rust needed) and
# passes `metronet demo`, the command-line and the release tests, run from
# the unpacked sdist against the installed build.
#   tools/sdist_test.sh dist/metronet-*.tar.gz
set -euo pipefail
sdist="$(realpath "$1")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
tar -xzf "$sdist" -C "$work"
src="$(echo "$work"/metronet-*/)"
for f in Cargo.lock python/metronet/templates/network.xlsx python/metronet/templates/transform.xlsx \
         python/metronet/templates/pose.xlsx tests/conftest.py tests/reference/make_cases.py; do
  test -f "$src/$f" || { echo "sdist test: $f is missing from $(basename "$sdist")" >&2; exit 1; }
done
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip install --quiet "$sdist[test]"
cd "$src"
export PATH="$work/venv/bin:$PATH"
where="$(python -c 'import metronet; print(metronet.__file__)')"
case "$where" in
  "$work/venv/"*) ;;
  *) echo "sdist test: metronet imported from $where, not the installed build" >&2; exit 1 ;;
esac
metronet demo "$work/demo" >/dev/null
python -m pytest tests/test_cli.py tests/test_release.py -q -p no:cacheprovider
echo "sdist test: $(basename "$sdist") built and ran"
