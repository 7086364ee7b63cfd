#!/usr/bin/env bash
# Set-up for `make demo` / `make test` on a fresh Debian/Ubuntu machine (or any machine that
# already has a Vulkan driver): a Vulkan driver, then .venv with the package and its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"

have_vulkan() {
    # the loader (libvulkan.so.1) and at least one ICD manifest
    local libs icd
    libs="$(ldconfig -p 2>/dev/null || true)"
    case "$libs" in *libvulkan.so.1*) ;; *) return 1 ;; esac
    for icd in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json; do
        [ -e "$icd" ] && return 0
    done
    return 1
}

apt_install() {
    if [ "$(id -u)" != 0 ]; then
        echo "setup: need root to install: apt-get install $* (or install them yourself)" >&2
        exit 1
    fi
    if [ ! -f /tmp/.wgpu-illum-apt-updated ]; then
        apt-get update -qq && touch /tmp/.wgpu-illum-apt-updated
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

if ! have_vulkan; then
    echo "setup: no Vulkan driver found; installing Mesa lavapipe (mesa-vulkan-drivers libvulkan1)" >&2
    apt_install mesa-vulkan-drivers libvulkan1
fi

# optional: Mesa's OSMesa for the check against OpenGL fixed-function lighting (its tests skip without)
libs="$(ldconfig -p 2>/dev/null || true)"
if [[ "$libs" != *libOSMesa.so* ]]; then
    if [ "$(id -u)" = 0 ]; then
        apt_install libosmesa6 || echo "setup: libosmesa6 not installed; the OpenGL comparison tests will skip" >&2
    fi
fi

if [ ! -x .venv/bin/python ]; then
    if ! "$PY" -m venv .venv 2>/dev/null; then
        rm -rf .venv
        echo "setup: '$PY -m venv' failed; installing python3-venv" >&2
        apt_install python3-venv
        "$PY" -m venv .venv
    fi
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install -q -e '.[test,gl,ray,video]'
touch .venv/.installed
