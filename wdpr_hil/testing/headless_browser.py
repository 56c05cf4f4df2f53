"""Open a report page in headless Chromium (Debian's, through chromedriver and Selenium).

Used by the tests (does every figure load, is the criteria table there) and
by ``scripts/docs_report_png.py`` (the README's picture).  Chromium is started
with a fresh profile and without its background connections, which a closed
network refuses.
"""

import dataclasses
import shutil
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars"]
WINDOW = (1100, 1400)  # window size, px


class BrowserUnavailable(RuntimeError):
    """Chromium, chromedriver or Selenium is missing."""


@dataclasses.dataclass
class PageCheck:
    """What the browser made of a report page.

    Attributes
    ----------
    ready_state : str
        ``document.readyState`` after loading.
    images : list of dict
        Per ``<img>``: ``figure`` (slug of its ``<figure>``), ``complete``,
        ``natural_width`` and ``natural_height`` (px of the decoded image, 0 when it
        failed to load) and ``shown_width`` (px on the page).
    figures : int
        Number of ``<figure data-report-figure>`` elements.
    table_rows : dict of str to int
        Table id -> number of body rows, for every table with an id.
    tables_shown : dict of str to bool
        Table id -> whether it has a size on the page.
    """

    ready_state: str
    images: list
    figures: int
    table_rows: dict
    tables_shown: dict

    def images_not_loaded(self):
        """The figures whose image did not load (list of slugs)."""
        return [i["figure"] for i in self.images
                if not (i["complete"] and i["natural_width"] > 0 and i["natural_height"] > 0
                        and i["shown_width"] > 0)]


_CHECK_SCRIPT = """
const images = Array.from(document.images).map(img => ({
    figure: img.closest('figure') ? img.closest('figure').dataset.reportFigure : null,
    complete: img.complete, natural_width: img.naturalWidth,
    natural_height: img.naturalHeight, shown_width: img.getBoundingClientRect().width}));
const rows = {}, shown = {};
for (const t of document.querySelectorAll('table[id]')) {
    rows[t.id] = t.tBodies.length ? t.tBodies[0].rows.length : 0;
    const r = t.getBoundingClientRect();
    shown[t.id] = r.width > 0 && r.height > 0;
}
return {ready_state: document.readyState, images: images,
        figures: document.querySelectorAll('figure[data-report-figure]').length,
        table_rows: rows, tables_shown: shown};
"""


class HeadlessChromium:
    """A headless Chromium session; use as a context manager."""

    def __init__(self, chromium=CHROMIUM, chromedriver=CHROMEDRIVER, window=WINDOW):
        try:
            from selenium import webdriver
            from selenium.webdriver.chrome.service import Service
        except ImportError as err:
            raise BrowserUnavailable(f"Selenium is not installed ({err}); "
                                     "run scripts/install.sh") from None
        for path in (chromium, chromedriver):
            if not Path(path).is_file():
                raise BrowserUnavailable(f"{path} is missing: scripts/install.sh installs "
                                         "Debian's chromium and chromium-driver")
        self._window = tuple(window)
        self._profile = tempfile.mkdtemp(prefix="wdpr-chromium-")
        options = webdriver.ChromeOptions()
        options.binary_location = chromium
        for flag in CHROMIUM_FLAGS + [f"--user-data-dir={self._profile}",
                                      f"--window-size={window[0]},{window[1]}"]:
            options.add_argument(flag)
        # An explicit driver path: Selenium Manager never tries to download one.
        try:
            self._driver = webdriver.Chrome(service=Service(chromedriver), options=options)
        except Exception:
            shutil.rmtree(self._profile, ignore_errors=True)
            raise

    def check(self, page):
        """Load ``page`` (a path) and return a :class:`PageCheck`."""
        self._driver.get(Path(page).resolve().as_uri())
        return PageCheck(**self._driver.execute_script(_CHECK_SCRIPT))

    def screenshot(self, page, png_path, element_id=None):
        """Save a PNG of ``page`` (the whole page, or the element ``element_id``)."""
        from selenium.webdriver.common.by import By
        self._driver.get(Path(page).resolve().as_uri())
        # A window as tall as the page: Chromium only paints what is in the window.
        height = self._driver.execute_script("return document.body.scrollHeight")
        self._driver.set_window_size(self._window[0], height + 100)
        try:
            if element_id is None:
                self._driver.save_screenshot(str(png_path))
            else:
                self._driver.find_element(By.ID, element_id).screenshot(str(png_path))
        finally:
            self._driver.set_window_size(*self._window)

    def close(self):
        self._driver.quit()
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
