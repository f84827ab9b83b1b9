#!/usr/bin/env bash
# Installs what the build and the tests need on a fresh Debian machine with Rust:
# libclang (bindgen, for fmi-sys), a C++ compiler (libFuzzer, for scripts/fuzz.sh), a TrueType
# font for the plots, openssl (test certificates), Chromium (the dashboard's browser test),
# libtbb12 (ecospy's library links it), and a Python venv with fmpy, fmu-manipulation-toolbox,
# eclipse-zenoh, pytest, websocket-client, pillow and the SSP masters libcosimpy and ecospy.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ls /usr/lib/llvm-*/lib/libclang.so* >/dev/null 2>&1 || ! ls /usr/lib/llvm-*/lib/clang/*/include/stddef.h >/dev/null 2>&1; then
    echo "setup: installing libclang-dev (needed by bindgen)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libclang-dev >/dev/null
fi

if ! command -v c++ >/dev/null 2>&1; then
    echo "setup: installing g++ (libfuzzer-sys compiles libFuzzer, for scripts/fuzz.sh)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq g++ >/dev/null
fi

if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
    echo "setup: installing fonts-dejavu-core (plot labels)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq fonts-dejavu-core >/dev/null
fi

if ! command -v openssl >/dev/null; then
    echo "setup: installing openssl (scripts/gen-certs.sh, the security tests)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq openssl >/dev/null
fi

if ! command -v chromium >/dev/null; then
    echo "setup: installing chromium (the dashboard's browser test drives it headless)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi

if ! ls /usr/lib/*/libtbb.so.12 >/dev/null 2>&1; then
    echo "setup: installing libtbb12 (ecospy's shared library links libtbb.so.12)"
    if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libtbb12 >/dev/null
fi

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import fmpy, fmpy.validation, pytest, pytest_timeout, scipy, fmu_manipulation_toolbox, zenoh, websocket, PIL, libcosimpy, ecospy" 2>/dev/null; then
    echo "setup: creating the Python venv (.venv)"
    python3 -m venv .venv
    .venv/bin/pip install -q --upgrade pip
    .venv/bin/pip install -q -r tests/python/requirements.txt
fi
