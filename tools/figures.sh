#!/usr/bin/env bash
# The pictures of README.md and docs/postprocessing.md, drawn from full runs of shipped cases
# by the project's own commands:
#   docs/figures/dam_break_pressure.png     the 2D dam break at its end (python -m parsph.plot)
#   docs/figures/postprocessing_paraview.png  the Buchner dam break in ParaView (tools/render_paraview.py)
#   docs/figures/postprocessing_probe.png   its P1 probe (python -m parsph.plot --probe)
# Usage: tools/figures.sh [DAM_BREAK_RUN BUCHNER_RUN]   (existing runs: only draw)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=tools/setup_env.sh
source "$here/tools/setup_env.sh"
cd "$here"
db="${1:-}" bu="${2:-}"
if [ -n "$db" ] && [ -z "$bu" ]; then
    echo "tools/figures.sh: give both runs (DAM_BREAK_RUN BUCHNER_RUN) or none" >&2
    exit 2
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
if [ -z "$db" ]; then
    db="$tmp/db" bu="$tmp/bu"
    mpirun -n 2 "$PARSPH_PY" -m parsph dam_break_2d --out "$db" >/dev/null
    mpirun -n 2 "$PARSPH_PY" -m parsph dam_break_buchner --out "$bu" >/dev/null
fi
mkdir -p docs/figures
"$PARSPH_PY" -m parsph.plot "$db" --field pressure --steps last --png-dir "$tmp/plots" --size 3.2 >/dev/null
cp "$(ls "$tmp"/plots/pressure_*.png | tail -n 1)" docs/figures/dam_break_pressure.png
# just after the surge hits the far wall (the P1 probe's rise)
xvfb-run -a pvpython tools/render_paraview.py "$bu/dam_break_buchner.xdmf" docs/figures/postprocessing_paraview.png \
    --walls --time 1.1 --size 1000 360 >/dev/null
"$PARSPH_PY" -m parsph.plot "$bu" --probe P1 --png-dir "$tmp/plots" --size 3.2 >/dev/null
cp "$tmp/plots/probe_P1.png" docs/figures/postprocessing_probe.png
ls docs/figures
