#!/usr/bin/env bash
# The test command (README, and what .ci/run calls): make what the tests need, then
# `cargo test --release --features learned`. Needs Rust (cargo) and python3 with venv; installs, inside this
# clone only:
#   target/test-venv/   a Python venv with the `klayout` package (the tests cross-check our GDS
#                       with KLayout); METAFAB_TEST_VENV names another folder
#   a TrueType font     DejaVu Sans for plot labels: the system's if present, else apt-get
#                       fonts-dejavu-core when allowed, else matplotlib's copy in the venv
#   chromium            Debian's headless browser for the report's browser test, when allowed
# Runs with the `learned` feature (the learned restorer on burn: a heavy first build, about
# 8 to 13 minutes on 2 cores; later builds reuse it). Arguments are passed to `cargo test`
# (for example a test-name filter).
set -euo pipefail
cd "$(dirname "$0")/.."
# apt-get never asks: no debconf prompt can hold a CI run.
export DEBIAN_FRONTEND=noninteractive

VENV="${METAFAB_TEST_VENV:-$PWD/target/test-venv}"
if ! "$VENV/bin/python" -c 'import klayout.db' >/dev/null 2>&1; then
  echo "tests/run.sh: installing klayout into $VENV" >&2
  python3 -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check klayout
fi
export METAFAB_PYTHON="$VENV/bin/python"

DEJAVU=/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf
if [ -z "${METAFAB_FONT:-}" ] && [ ! -f "$DEJAVU" ]; then
  if command -v apt-get >/dev/null 2>&1; then
    (sudo -n apt-get install -y -q fonts-dejavu-core || apt-get install -y -q fonts-dejavu-core) >/dev/null 2>&1 || true
  fi
  if [ ! -f "$DEJAVU" ]; then
    echo "tests/run.sh: installing matplotlib into $VENV for its DejaVu Sans" >&2
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check matplotlib
    METAFAB_FONT="$("$VENV/bin/python" -c 'import matplotlib, os; print(os.path.join(matplotlib.get_data_path(), "fonts/ttf/DejaVuSans.ttf"))')"
    export METAFAB_FONT
  fi
fi

# Headless Chromium for the report's browser test (tests/report.rs): Debian's chromium when
# missing. When a browser is there the test must run (METAFAB_REQUIRE_CHROMIUM=1 makes a
# missing one a failure, not a skip); when none could be installed the test says SKIPPED loudly.
if [ -z "${METAFAB_CHROMIUM:-}" ] && ! command -v chromium >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1; then
    echo "tests/run.sh: installing chromium for the report's browser test" >&2
    (sudo -n apt-get install -y -q chromium || apt-get install -y -q chromium \
      || { (sudo -n apt-get update -q || apt-get update -q) && \
           (sudo -n apt-get install -y -q chromium || apt-get install -y -q chromium); }) >/dev/null 2>&1 || true
  fi
fi
if [ -n "${METAFAB_CHROMIUM:-}" ] || command -v chromium >/dev/null 2>&1; then
  export METAFAB_REQUIRE_CHROMIUM=1
else
  echo "tests/run.sh: WARNING: no chromium could be installed; the report's browser test will be SKIPPED" >&2
fi

exec cargo test --release --features learned "$@"
