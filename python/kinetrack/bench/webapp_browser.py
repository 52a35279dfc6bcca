"""Headless Chromium for the web app's browser tests and `kinetrack bench webapp`: Debian's
`chromium` driven by Selenium through Debian's `chromedriver` (Selenium's own driver download and
Playwright's browser download cannot work on a closed network), with a fresh profile directory,
no background networking, and the page's console kept for the "no console errors" checks."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
    "--enable-unsafe-swiftshader",  # WebGL in software, without the deprecation warning
    "--mute-audio",
)


def browser_missing() -> str | None:
    """Why the browser cannot run here (a message naming what is missing), or None."""
    for exe, pkg in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not exe.exists():
            return f"{exe} not found (Debian package {pkg}; scripts/install-browser.sh installs it)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "the Python package selenium is not installed (pip install selenium)"
    return None


@dataclass
class Browser:
    """One Chromium with its own profile directory; `driver` is the Selenium WebDriver."""

    width: int = 1280
    height: int = 800
    driver: object = None
    profile_dir: str = field(default="")

    def __enter__(self) -> Browser:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.profile_dir = tempfile.mkdtemp(prefix="kinetrack-chromium-")
        opts = webdriver.ChromeOptions()
        opts.binary_location = str(CHROMIUM)
        for flag in FLAGS:
            opts.add_argument(flag)
        opts.add_argument(f"--user-data-dir={self.profile_dir}")
        opts.add_argument(f"--window-size={self.width},{self.height}")
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        self.driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
        self.driver.set_page_load_timeout(30)
        self.driver.set_script_timeout(30)
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self.driver is not None:
                self.driver.quit()
        finally:
            shutil.rmtree(self.profile_dir, ignore_errors=True)

    def console(self) -> list[dict]:
        """Console entries since the last call (Chromium hands each out once)."""
        return self.driver.get_log("browser")

    def console_errors(self, allow: tuple[str, ...] = ()) -> list[str]:
        """SEVERE console entries since the last call, except those containing an `allow` text."""
        return [
            e["message"] for e in self.console() if e["level"] == "SEVERE" and not any(a in e["message"] for a in allow)
        ]

    def resize(self, width: int, height: int) -> None:
        self.driver.set_window_size(width, height)
        # The window includes no chrome in headless mode, so the viewport is the window.
        self.width, self.height = width, height
