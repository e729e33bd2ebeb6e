#!/usr/bin/env bash
# Install what is missing (quick the second time), then run the `benchmark` CLI with the given arguments.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
exec .venv/bin/benchmark "$@"
