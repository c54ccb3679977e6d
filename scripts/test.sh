#!/usr/bin/env bash
# Runs every test: formatting, lints, the Rust unit and integration tests, and the interop tests
# against the real pymavlink, MAVSDK and MAVProxy (in a virtual environment this script creates
# in .venv).
set -euo pipefail
cd "$(dirname "$0")/.."
# The flight logs of the runs the tests start go here, not into the source tree.
export LOG_DIR="${TMPDIR:-/tmp}/ballbot-test-logs"

echo "== cargo fmt"
cargo fmt --all -- --check
echo "== layout"
# The algorithms' crate depends on nothing of the product's tools, its dev-dependencies included.
forbidden=$(cargo tree -p ballbot-control --prefix none \
  | grep -E '^(clap|tokio|foxglove|plotters|indicatif|mcap) ' || true)
if [ -n "$forbidden" ]; then
  echo "ballbot-control depends on: $forbidden" >&2
  exit 1
fi
# No function over 120 lines and no file over 600 in the wiring, the algorithms and the CLI.
python3 scripts/long_functions.py control/src autopilot/src/core autopilot/src/runtime \
  autopilot/src/mpc autopilot/src/identify autopilot/src/mission autopilot/src/bin
echo "== cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings
echo "== cargo test"
cargo test --workspace
echo "== python interop tests"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt \
  -r tests/gcs/requirements.txt
# MAVProxy without its GUI dependencies (vtk, OpenCV, matplotlib): headless is enough.
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps \
  -r tests/gcs/requirements-nodeps.txt
# The binaries the interop tests start (the whole workspace at once, with the test hooks the
# test build above has through the tests' dev-dependencies: the same features, so nothing is
# compiled again).
cargo build --quiet --profile test --workspace --bins --features autopilot/test-hooks
BALLBOT_BIN_DIR="${CARGO_TARGET_DIR:-$PWD/target}/debug" .venv/bin/python -m pytest -q tests/python tests/gcs
