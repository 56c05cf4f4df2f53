"""Test helpers shipped with the package: the user-mode-linux vcan runner and the
headless Chromium check (Selenium: the ``test`` extra)."""
