#!/usr/bin/env bash
# The README's picture: the shipped 2D dam break on 2 ranks to its end (T = t sqrt(2g/a) = 3),
# the last output step's fluid coloured by pressure (walls grey, not in the colour scale),
# drawn by the project's own quick look:  tools/readme_figure.sh [RUN_DIR]
# With RUN_DIR (an existing run of dam_break_2d) it only draws.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=tools/setup_env.sh
source "$here/tools/setup_env.sh"
cd "$here"
out="${1:-}"
if [ -z "$out" ]; then
    out="$(mktemp -d)"
    trap 'rm -rf "$out"' EXIT
    mpirun -n 2 "$PARSPH_PY" -m parsph dam_break_2d --out "$out" >/dev/null
fi
"$PARSPH_PY" -m parsph.plot "$out" --field pressure --steps last --png-dir "$out/plots" --size 3.2 >/dev/null
cp "$(ls "$out"/plots/pressure_*.png | tail -n 1)" docs/figures/dam_break_pressure.png
echo docs/figures/dam_break_pressure.png
