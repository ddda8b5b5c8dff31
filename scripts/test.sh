#!/usr/bin/env bash
# The repository's full test command (what CI runs through .ci/run):
#   1. the Rust suite (`cargo test`, default members: everything but crates/py), then the
#      `openvr` feature (installs cmake, g++ and libclang-dev if missing);
#   2. the Python package built from this checkout into .venv (`pip install .`, maturin)
#      and its pytest suites (crates/py/tests, tests/python), against the debug binary.
# Needs only Rust and Python 3.9+; safe to run repeatedly (the venv and cargo's target dir
# are reused, so later runs rebuild incrementally).
set -euo pipefail
cd "$(dirname "$0")/.."

# A clean build of everything this script builds needs several GB under target/; fail
# early with a clear message instead of a linker "No space left on device" half-way.
need_gb=12
target_dir=${CARGO_TARGET_DIR:-target}
mkdir -p "$target_dir"
free_kb=$(df -Pk "$target_dir" | awk 'NR == 2 {print $4}')
if [ -n "$free_kb" ] && [ "$free_kb" -lt $((need_gb * 1024 * 1024)) ]; then
    echo "error: only $((free_kb / 1024 / 1024)) GB free for $target_dir; a clean test build" \
        "needs about $need_gb GB: free some disk (for example 'cargo clean' in old checkouts)" >&2
    exit 1
fi

echo "== cargo test"
cargo test

echo "== cargo test, openvr feature (live SteamVR input, crates/vr-io)"
# openvr_sys builds the OpenVR SDK with cmake and g++ and generates its bindings with
# bindgen, which needs libclang (Debian's libclang-dev), even for `cargo check`. Required,
# not skipped: the feature must keep building. No SteamVR here, so the tests check the
# conversions, the recorder and the "no VR runtime" error.
openvr_pkgs=()
command -v cmake >/dev/null || openvr_pkgs+=(cmake)
command -v g++ >/dev/null || openvr_pkgs+=(g++)
if ! dpkg-query -W -f='${Status}' libclang-dev 2>/dev/null | grep -q 'ok installed'; then
    openvr_pkgs+=(libclang-dev)
fi
if [ ${#openvr_pkgs[@]} -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${openvr_pkgs[@]}"
    elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        sudo apt-get update -qq
        sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${openvr_pkgs[@]}"
    else
        echo "error: the openvr feature needs ${openvr_pkgs[*]} and this user cannot install" \
            "them: run 'apt-get install ${openvr_pkgs[*]}' as root, then this script again" >&2
        exit 1
    fi
fi
# The OpenVR code lives in vr-io; the root feature only forwards to it. Building the root
# crate with the feature too would rebuild openvr_sys (about 6 CPU-minutes) under another
# feature set, so that check (`cargo test --features openvr --test record_cli`) is left to
# developers touching `clothtool record` (docs/openvr.md).
cargo test -p vr-io --features openvr

echo "== cargo build (the binary the Python tests compare against)"
cargo build
export CLOTHTOOL_BIN="$PWD/target/debug/clothtool"

echo "== python venv"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
# maturin, run by pip as the build backend, is looked up on PATH.
export PATH="$PWD/.venv/bin:$PATH"
python -m pip install -q --upgrade pip
# The test extra (pyproject.toml): pytest, maturin, matplotlib, dask[bag], distributed, mcap,
# mcap-protobuf-support, scikit-learn, playwright (drives /usr/bin/chromium for the serve page),
# rerun-sdk (Python 3.10+).
test_deps=$(python - <<'PY'
import tomllib
with open("pyproject.toml", "rb") as f:
    print("\n".join(tomllib.load(f)["project"]["optional-dependencies"]["test"]))
PY
) || test_deps=""
if [ -n "$test_deps" ]; then
    mapfile -t deps <<<"$test_deps"
    python -m pip install -q numpy "${deps[@]}"
else
    # Python < 3.11 has no tomllib: install the extra through pip itself (this also builds
    # the package once with build isolation).
    python -m pip install -q ".[test]"
fi

echo "== pip install . (maturin, release build)"
# --no-build-isolation reuses the venv's maturin and keeps the Rust build incremental.
python -m pip install -q --no-build-isolation --force-reinstall --no-deps .

echo "== browser test dependencies (tests/python/test_serve_browser.py)"
# Debian's Chromium for Playwright (a Playwright browser download does not work here), and
# the iwer WebXR emulator from npm into the gitignored .test-deps/.
# Both are required: the test command runs the browser tests, it does not skip them.
if [ ! -x /usr/bin/chromium ]; then
    if [ "$(id -u)" -eq 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium
    elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        sudo apt-get update -qq
        sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium
    else
        echo "error: /usr/bin/chromium is missing and this user cannot install it:" \
            "run 'apt-get install chromium' as root, then this script again" >&2
        exit 1
    fi
fi
if [ ! -f .test-deps/node_modules/iwer/build/iwer.min.js ]; then
    if ! command -v npm >/dev/null; then
        echo "error: npm is missing; it installs the iwer WebXR emulator for the XR browser test" >&2
        exit 1
    fi
    mkdir -p .test-deps
    npm install --silent --no-audit --no-fund --prefix .test-deps iwer@2.5.0
fi
# Tell the browser tests not to skip when something above is missing.
export CLOTHTOOL_REQUIRE_BROWSER=1

echo "== pytest"
suites=(crates/py/tests)
if [ -d tests/python ]; then
    suites+=(tests/python)
fi
python -m pytest -q "${suites[@]}"
