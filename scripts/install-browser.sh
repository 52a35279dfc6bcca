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

. "$(dirname "$0")/apt-install.sh"
apt_install install-browser chromium chromium-driver fonts-dejavu-core
echo "browser: $(/usr/bin/chromium --version 2>/dev/null | head -n1)"
