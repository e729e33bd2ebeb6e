#!/usr/bin/env bash
# Install everything astar-nav-bench needs on a fresh Debian bookworm machine:
# system packages for CPU Vulkan rendering (Mesa >= 24 lavapipe from bookworm-backports),
# open3d's shared libraries, Chromium for the leaderboard page test, and the .venv.
# Idempotent: a second run only checks stamps and returns in well under a second.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
STAMP_SYS=/var/lib/astarnav-system.stamp
STAMP_VENV=.venv/.astarnav-installed
SYS_VERSION=3   # bump when the system package list changes
HASH=$(cat pyproject.toml scripts/bootstrap.sh | sha256sum | cut -c1-16)

log() { printf '[bootstrap] %s\n' "$*" >&2; }

install_system() {
  if [ -f "$STAMP_SYS" ] && [ "$(cat "$STAMP_SYS")" = "$SYS_VERSION" ]; then return; fi
  if [ "$(id -u)" != 0 ]; then
    log "system packages missing and not root: install mesa-vulkan-drivers (>=24, bookworm-backports), libvulkan1, libusb-1.0-0, libgl1, chromium"
    return
  fi
  log "installing system packages (Vulkan lavapipe from bookworm-backports, open3d libs, chromium)"
  if ! grep -rqs bookworm-backports /etc/apt/sources.list /etc/apt/sources.list.d/; then
    cat > /etc/apt/sources.list.d/astarnav-backports.sources <<SRC
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
  apt-get install -y -qq libusb-1.0-0 libgl1 libgomp1 chromium >/dev/null
  echo "$SYS_VERSION" > "$STAMP_SYS"
}

install_venv() {
  if [ -f "$STAMP_VENV" ] && [ "$(cat "$STAMP_VENV")" = "$HASH" ]; then return; fi
  log "creating .venv and installing the project (torch 2.13.0 CPU wheel first)"
  [ -x .venv/bin/python ] || python3 -m venv .venv
  .venv/bin/pip install -q --upgrade pip >/dev/null
  .venv/bin/pip install -q torch==2.13.0
  .venv/bin/pip install -q -e ".[dev]"
  echo "$HASH" > "$STAMP_VENV"
}

install_system
install_venv
