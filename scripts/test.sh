#!/usr/bin/env bash
# Install what is missing (quick the second time), then run the whole test suite, slow end-to-end tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
# one OpenMP thread per process: open3d's TSDF and torch stall when their OpenMP teams share 2 cores with
# lavapipe (measured: TSDF integration 30 -> 0.5 frames/s); the tests set their own torch threads anyway
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
# one pytest worker per core (ASTARNAV_TEST_WORKERS overrides, 0 = serial), whole files per worker so that
# module fixtures (a home, a trained VAE) are built once: measured 2 workers vs 1 in the README
exec .venv/bin/pytest -q -n "${ASTARNAV_TEST_WORKERS:-auto}" --dist loadfile "$@"
