#!/usr/bin/env bash
# Prepare a machine for lightlab: the system libraries it needs, a virtual environment in .venv,
# and the package installed into it with its extras. Safe to run again: each step checks first.
#
#   scripts/setup.sh [EXTRAS]      EXTRAS defaults to "test,distributed" (pip extras of pyproject.toml)
#
# Environment: PYTHON (default python3, must be >= 3.11), VENV (default .venv).
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv}
EXTRAS=${1:-test,distributed}

say() { printf 'setup: %s\n' "$*" >&2; }
as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo "$@"; else return 1; fi
}
APT_LOG=$(mktemp)
trap 'rm -f "$APT_LOG"' EXIT
APT_WHY=""
# apt waits up to 5 minutes for another apt or dpkg process to release its lock instead of failing at
# once; when it fails, APT_WHY holds what really failed (its last error line), for the message
apt_install() {
    APT_WHY=""
    if ! command -v apt-get >/dev/null; then APT_WHY="no apt-get on this machine"; return 1; fi
    if [ "$(id -u)" != 0 ] && ! { command -v sudo >/dev/null && sudo -n true 2>/dev/null; }; then
        APT_WHY="not root, and sudo is not available without a password"; return 1
    fi
    local apt=(apt-get -o DPkg::Lock::Timeout=300 -y -qq)
    as_root env DEBIAN_FRONTEND=noninteractive "${apt[@]}" install "$@" >"$APT_LOG" 2>&1 && return 0
    if as_root "${apt[@]}" update >"$APT_LOG" 2>&1 \
        && as_root env DEBIAN_FRONTEND=noninteractive "${apt[@]}" install "$@" >"$APT_LOG" 2>&1; then
        return 0
    fi
    APT_WHY="apt-get: $(grep -E '^(E|W):' "$APT_LOG" | tail -n 1 || true)"
    [ "$APT_WHY" = "apt-get: " ] && APT_WHY="apt-get: $(tail -n 1 "$APT_LOG")"
    return 1
}

# 1. Python >= 3.11 with venv.
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    say "lightlab needs Python >= 3.11; '$PYTHON' is $("$PYTHON" --version 2>&1 || echo missing). Set PYTHON=python3.11 (or newer)."
    exit 2
fi

# 2. A libLLVM that Dr.Jit's LLVM backend can use. Dr.Jit loads the newest libLLVM it finds; with
#    libLLVM 15 the first Mitsuba kernel aborts the process (fminimum cannot be selected) and 14 is
#    refused, so llvm_ad_rgb needs 16 or newer. Debian 12 ships 14/15 by default and has libllvm19.
llvm_versions() {
    { ldconfig -p 2>/dev/null || true; } | grep -oE 'libLLVM(-[0-9]+|\.so\.[0-9]+)' | grep -oE '[0-9]+' | sort -n | uniq
}
newest_llvm=$(llvm_versions | tail -n 1)
if [ -n "${DRJIT_LIBLLVM_PATH:-}" ]; then
    say "DRJIT_LIBLLVM_PATH=$DRJIT_LIBLLVM_PATH is set; using it as given ('lightlab doctor' checks it)."
elif [ -z "$newest_llvm" ] || [ "$newest_llvm" -lt 16 ]; then
    say "newest libLLVM here is ${newest_llvm:-none}; Mitsuba's llvm_ad_rgb needs >= 16: installing libllvm19"
    if apt_install libllvm19; then
        say "installed libllvm19"
    else
        say "could not install libllvm19 ($APT_WHY). Without it lightlab falls back to the slow"
        say "scalar_rgb variant. Fix: 'sudo apt-get install libllvm19' (Debian 12+/Ubuntu 24.04+), or point"
        say "DRJIT_LIBLLVM_PATH at a libLLVM.so of version 16 or newer."
    fi
fi

# 2b. Headless Chromium for the report's page test (tests/test_report_browser.py), with the test
#     extra only: Debian's chromium and chromium-driver, installed where either is missing.
if [[ ",$EXTRAS," == *",test,"* ]] && { [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; }; then
    if apt_install chromium chromium-driver; then
        say "installed chromium and chromium-driver (the report's page test)"
    else
        say "could not install chromium and chromium-driver ($APT_WHY): the report's page test will be"
        say "skipped. Fix: 'sudo apt-get install chromium chromium-driver' (Debian/Ubuntu)."
    fi
fi

# 3. The virtual environment.
if [ ! -x "$VENV/bin/python" ]; then
    if ! "$PYTHON" -m venv "$VENV" >/dev/null 2>&1; then
        rm -rf "$VENV"
        pyver=$("$PYTHON" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
        say "'$PYTHON -m venv' failed: installing python3-venv"
        apt_install python3-venv "python${pyver}-venv" || apt_install python3-venv || {
            say "cannot create a virtual environment: install python3-venv (sudo apt-get install python3-venv)"; exit 2; }
        "$PYTHON" -m venv "$VENV"
    fi
fi

# 4. The package with its extras, re-installed only when pyproject.toml changed. Editable: the
#    shipped scenes and their committed references stay in reference_scenes/ (package data of
#    lightlab.reference_scenes; 'pip install .' or a wheel copies them into site-packages instead).
#    setuptools >= 77 (SPDX license strings) in the environment lets tests/test_install.py build the wheel offline.
stamp="$VENV/.lightlab-installed-$EXTRAS"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    say "installing lightlab[$EXTRAS] into $VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip 'setuptools>=77' >/dev/null 2>&1 || true
    "$VENV/bin/python" -m pip install -q -e ".[$EXTRAS]"
    touch "$stamp"
fi
