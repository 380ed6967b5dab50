#!/usr/bin/env bash
# Run a parsph case under MPI:  ./run_mpi.sh [-n RANKS] CASE [parsph options] [PETSc options]
# e.g.  ./run_mpi.sh -n 2 taylor_green --steps 20 -pressure_snes_monitor
# Sets up the environment on first use (tools/setup_env.sh). More ranks than cores are
# run oversubscribed.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
nranks=2
if [ "${1:-}" = "-n" ] || [ "${1:-}" = "-np" ]; then nranks="$2"; shift 2; fi
case "$nranks" in ''|*[!0-9]*|0) echo "run_mpi.sh: -n takes a positive number of ranks, got '$nranks'" >&2; exit 2;; esac
# shellcheck source=tools/setup_env.sh
source "$here/tools/setup_env.sh"
# mpirun passes SIGTERM / Ctrl-C on to the ranks this many seconds after it gets it and kills
# them as many seconds later; OpenMPI's default (1 s) is shorter than a large case's step and
# checkpoint, so the ranks get longer unless the caller chose (docs/errors.md, signals).
export OMPI_MCA_odls_base_sigkill_timeout="${OMPI_MCA_odls_base_sigkill_timeout:-10}"
extra=()
[ "$nranks" -gt "$(nproc)" ] && extra+=(--oversubscribe)
exec mpirun -n "$nranks" "${extra[@]}" "$PARSPH_PY" -m parsph "$@"
