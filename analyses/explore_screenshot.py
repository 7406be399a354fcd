"""The documentation's picture of ``rtplan explore``: the page on the bundled model in headless
Chromium (Debian's chromium and chromium-driver), once the Pareto front and the rule have
arrived. Usage: ``python analyses/explore_screenshot.py docs/images/explore.png``."""

from __future__ import annotations

import sys
from pathlib import Path


def main(out: str) -> int:
    from selenium.webdriver.support.ui import WebDriverWait

    from rtplan.explore.server import serving
    from rtplan.model import load_model
    sys.path.insert(0, str(Path(__file__).parent))
    from browser import chromium
    with serving(load_model()) as url, chromium(1500, 1250) as driver:
        driver.get(url + "/")
        WebDriverWait(driver, 120).until(lambda d: d.execute_script(
            "return document.getElementById('pareto').dataset.state === 'done' && "
            "document.getElementById('rule').dataset.state === 'done'"))
        driver.save_screenshot(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1] if len(sys.argv) > 1 else "explore.png"))
