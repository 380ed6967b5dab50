#!/usr/bin/env bash
# Run parsph's whole test suite:  ./run_tests.sh [pytest arguments]
# Installs what the tests need on first use (tools/setup_env.sh --with-tests), including
# ParaView's pvpython, which the output tests use to prove ParaView opens our files.
# The test files run on two pytest workers (pytest-xdist, a file to a worker): most tests wait
# on mpirun and Python start-up more than they compute. PARSPH_TEST_WORKERS=1 runs them in one.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=tools/setup_env.sh
source "$here/tools/setup_env.sh" --with-tests
cd "$here"
workers="${PARSPH_TEST_WORKERS:-2}"
if [ "$workers" -gt 1 ] && "$PARSPH_PY" -c "import xdist" 2>/dev/null; then
    exec "$PARSPH_PY" -m pytest -n "$workers" --dist loadfile "$@"
fi
exec "$PARSPH_PY" -m pytest "$@"
