#!/usr/bin/env bash
# Installs the system packages the tests and the demo need, when missing:
#   redis-server  (tests start their own on a free port)
#   libosmesa6    (offscreen MuJoCo rendering with MUJOCO_GL=osmesa)
#   chromium      (headless browser for the dashboard end-to-end tests, tests/integration/test_dashboard*.py)
#   xvfb          (a virtual X display for the `physhsi view` test, tests/integration/test_viewer.py)
# Idempotent and quick when everything is present. Needs root (or sudo) only when something is missing.
set -euo pipefail

need=()
command -v redis-server >/dev/null 2>&1 || need+=(redis-server)
ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so' || need+=(libosmesa6)
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v Xvfb >/dev/null 2>&1 || need+=(xvfb)

if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi

echo "physhsi: installing system packages: ${need[*]}"
if [ "$(id -u)" -eq 0 ]; then
  SUDO=""
elif command -v sudo >/dev/null 2>&1; then
  SUDO="sudo"
else
  echo "physhsi: error: missing system packages (${need[*]}) and not running as root." >&2
  echo "physhsi: install them with your package manager, e.g.: apt-get install ${need[*]}" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "physhsi: error: apt-get not found; install ${need[*]} with your package manager." >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
echo "physhsi: system packages installed."
