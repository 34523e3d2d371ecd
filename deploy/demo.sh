#!/usr/bin/env bash
# The main job behind `make demo`. Until the training service lands this is the CLI overview plus a
# self-check of the installation; later issues replace it with a real local training run.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
"$BIN/physhsi" --help
echo
"$BIN/physhsi" doctor
