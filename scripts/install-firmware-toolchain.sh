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

. "$(dirname "$0")/apt-install.sh"
apt_install install-firmware-toolchain gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
echo "firmware toolchain: $(arm-none-eabi-gcc --version | head -n1); $(qemu-system-arm --version | head -n1)"
