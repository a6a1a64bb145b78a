#!/usr/bin/env bash
# The Python package (crates/crane-py): a fresh venv, maturin, gymnasium, numpy and
# pytest from the package registry, the extension built in the dev profile (sharing
# the dependencies `cargo test` compiled), then its tests.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/ci-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet "maturin>=1.9,<2" "gymnasium>=1.0,<2" "numpy>=1.23" "pytest>=7"
VIRTUAL_ENV="$PWD/$venv" PATH="$PWD/$venv/bin:$PATH" \
  "$venv/bin/maturin" develop --manifest-path crates/crane-py/Cargo.toml
"$venv/bin/python" -m pytest -q crates/crane-py/tests
