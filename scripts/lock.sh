#!/usr/bin/env bash
# Regenerate environment.lock from .venv. Packages that are benchmark peers only (d3rlpy pins an
# older gymnasium, so it is installed with --no-deps by `make bench`) are left out.
set -euo pipefail
cd "$(dirname "$0")/.."
{
  echo "# Exact versions of every package in .venv (pip install -r environment.lock)."
  echo "# torch is the CPU build that lies on disk; keep it at 2.13.0. Regenerate: scripts/lock.sh"
  echo "# ml_dtypes stays at 0.6.0: 0.7.0 takes about 1.6 s more to import, in every JAX process."
  .venv/bin/pip freeze --all --exclude-editable 2>/dev/null \
    | grep -v -E "^(pip|otr-surgical-repro|d3rlpy|gym|gym-notices|gym_notices)=="
} > environment.lock
