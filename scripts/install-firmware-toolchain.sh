#!/bin/sh
# Installs the Cortex-M cross toolchain (gcc + newlib) and QEMU used by firmware/ and
# tests/test_firmware_qemu.py. Debian/Ubuntu only (apt-get); needs root or sudo.
# Idempotent: exits at once when all three tools are already on PATH.
set -eu

need=""
command -v arm-none-eabi-gcc >/dev/null 2>&1 || need="yes"
command -v qemu-system-arm >/dev/null 2>&1 || need="yes"
[ -f /usr/lib/arm-none-eabi/newlib/libc.a ] || [ -d /usr/lib/arm-none-eabi/newlib ] || need="yes"
if [ -z "$need" ]; then
    echo "firmware toolchain already installed: $(arm-none-eabi-gcc --version | head -n1); $(qemu-system-arm --version | head -n1)"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-firmware-toolchain: no apt-get here; install gcc-arm-none-eabi, newlib and qemu-system-arm by hand" >&2
    exit 1
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO="sudo"
    else
        echo "install-firmware-toolchain: needs root (or sudo) to run apt-get" >&2
        exit 1
    fi
fi

start=$(date +%s)
$SUDO apt-get update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends \
    gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
end=$(date +%s)
echo "firmware toolchain installed in $((end - start)) s: $(arm-none-eabi-gcc --version | head -n1); $(qemu-system-arm --version | head -n1)"
