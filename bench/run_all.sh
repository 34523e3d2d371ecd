#!/usr/bin/env bash
# Runs every benchmark in --quick mode; results are printed and recorded by hand in docs/benchmarks.md.
set -euo pipefail
cd "$(dirname "$0")/.."
shopt -s nullglob
for script in bench/*.py; do
  echo "== $script"
  .venv/bin/python "$script" --quick
done
