#!/usr/bin/env bash
# Runs every benchmark in --quick mode; results are printed and recorded by hand in docs/benchmarks.md.
set -euo pipefail
cd "$(dirname "$0")/.."
shopt -s nullglob
for script in bench/*.py; do
  # Needs its own venv (.venv-rllib) and several minutes: `make bench-rllib` runs it.
  [[ "$script" == bench/rllib_compare.py ]] && continue
  # A module the scripts share (bench/hopper_rollouts.py), not a benchmark of its own.
  grep -q '^if __name__ == "__main__":' "$script" || continue
  echo "== $script"
  .venv/bin/python "$script" --quick
done
