#!/usr/bin/env bash
# README command 2 (and CI): set up, build with -Werror, run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
CMAKE_ARGS="-DCLOUDGI_WERROR=ON ${CMAKE_ARGS:-}" scripts/setup.sh
cd "${BUILD_DIR:-build}"
ctest --output-on-failure -j"${JOBS:-2}" --timeout 900 "$@"
