#!/bin/sh
# Installs headless Chromium and its WebDriver from Debian's packages (chromium, chromium-driver)
# for tests/test_webapp_browser.py and `kinetrack bench webapp`. Debian/Ubuntu only (apt-get);
# needs root or sudo. Idempotent: exits at once when both programs are already there.
# Playwright's own browser download cannot work on a closed network; Debian's build is used instead.
set -eu

if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
    echo "browser already installed: $(/usr/bin/chromium --version 2>/dev/null | head -n1)"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-browser: no apt-get here; install chromium and chromium-driver by hand" >&2
    exit 1
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO="sudo"
    else
        echo "install-browser: needs root (or sudo) to run apt-get" >&2
        exit 1
    fi
fi

start=$(date +%s)
# Another install (e.g. the firmware toolchain) may hold dpkg's lock: wait for it rather than fail.
$SUDO apt-get -o DPkg::Lock::Timeout=600 update -q
DEBIAN_FRONTEND=noninteractive $SUDO apt-get -o DPkg::Lock::Timeout=600 install -y -q --no-install-recommends \
    chromium chromium-driver fonts-dejavu-core
end=$(date +%s)
echo "browser installed in $((end - start)) s: $(/usr/bin/chromium --version 2>/dev/null | head -n1)"
