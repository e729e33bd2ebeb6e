#!/usr/bin/env bash
# Install what is missing (quick the second time), then run the whole test suite, slow end-to-end tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# one OpenMP thread per process: open3d's TSDF and torch stall when their OpenMP teams share 2 cores with
# lavapipe (measured: TSDF integration 30 -> 0.5 frames/s); the tests set their own torch threads anyway
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
exec .venv/bin/pytest -q "$@"
