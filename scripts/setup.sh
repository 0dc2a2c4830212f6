#!/usr/bin/env bash
# Set up everything the suite needs on a fresh Debian 12 machine with Python 3.11.
# Idempotent: a second run only checks. Installs system packages when run as root
# (or with sudo available), then a virtual environment in .venv with the project.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(
  libegl1 libgl1 libgl1-mesa-dri libegl-mesa0   # headless OpenGL: EGL + Mesa llvmpipe
  libllvm19                                     # Dr.Jit's LLVM backend (Mitsuba llvm_ad_rgb)
  chromium                                      # the report's browser test
)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
    || echo "setup: could not install some of ${missing[*]}; the tests that need them will skip with the reason"
fi

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[test]'
echo "setup: ready (.venv/bin/conformance, .venv/bin/pytest)"
