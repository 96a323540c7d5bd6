#!/usr/bin/env bash
# Sets up everything wristctl needs on Debian 12, idempotently:
#   the Debian packages (AVR toolchain, simavr, clang), a venv in .venv, the package with its
#   native extension and test dependencies. Re-running it only redoes what is out of date.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(g++ make pkg-config gcc-avr avr-libc binutils-avr avrdude simavr libsimavr-dev libelf-dev clang chromium)
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >&2
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv" >&2
  "$PY" -m venv .venv
fi

# Reinstall when the package description or any C++ source that goes into the extension changed.
stamp=.venv/.wristctl-installed
if [ ! -f "$stamp" ] || [ -n "$(find pyproject.toml setup.py firmware sim protocol -newer "$stamp" -type f 2>/dev/null | head -n 1)" ]; then
  echo "setup: installing wristctl into .venv" >&2
  .venv/bin/python -m pip install -q --upgrade pip >&2
  .venv/bin/python -m pip install -q -e '.[test]' >&2
  touch "$stamp"
fi
