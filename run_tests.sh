#!/usr/bin/env bash
# Run parsph's whole test suite:  ./run_tests.sh [pytest arguments]
# Installs what the tests need on first use (tools/setup_env.sh --with-tests), including
# ParaView's pvpython, which the output tests use to prove ParaView opens our files.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=tools/setup_env.sh
source "$here/tools/setup_env.sh" --with-tests
cd "$here"
exec "$PARSPH_PY" -m pytest "$@"
