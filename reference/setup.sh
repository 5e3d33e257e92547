#!/usr/bin/env bash
# Installs what the differential tests need and fails loudly if it cannot:
#   - LAMMPS (Debian's `lammps` package, binary `lmp`) and Open MPI (`mpirun`), via apt-get;
#   - ASE in a virtual environment at <repo>/.venv (pinned in reference/requirements.txt).
# Idempotent: skips what is already present. Usage: bash reference/setup.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

if ! command -v lmp >/dev/null 2>&1; then
  echo "setup: installing LAMMPS with apt-get" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq lammps >/dev/null
fi
command -v lmp >/dev/null 2>&1 || { echo "setup: FAILED: lmp not found after apt-get install lammps" >&2; exit 1; }
# Open MPI comes with Debian's lammps package (mpi-default-bin); the MPI test needs it.
command -v mpirun >/dev/null 2>&1 || { echo "setup: FAILED: mpirun not found (Debian: apt-get install mpi-default-bin)" >&2; exit 1; }

if [ ! -x "$repo/.venv/bin/python" ]; then
  echo "setup: creating $repo/.venv" >&2
  python3 -m venv "$repo/.venv"
fi
if ! "$repo/.venv/bin/python" -c "import ase" >/dev/null 2>&1; then
  echo "setup: installing ASE into .venv" >&2
  "$repo/.venv/bin/pip" install -q -r "$repo/reference/requirements.txt"
fi
"$repo/.venv/bin/python" -c "import ase, numpy; print('setup: ASE', ase.__version__, 'numpy', numpy.__version__)" >&2
echo "setup: $(lmp -h | grep -m1 'Large-scale' | sed 's/ *Large-scale Atomic\/Molecular Massively Parallel Simulator - //')" >&2
