"""Open a ``vss analyze`` report in headless Chromium, check it, and save a screenshot.

    python scripts/report_screenshot.py out/report --screenshot docs/report.png

loads ``out/report/index.html`` (made by ``vss analyze ... --report out/report``), fails
when an image does not decode or the browser console logged an error, and saves the whole
page as a PNG (256 colours, to keep it small). ``test/test_report_browser.py`` uses the
same functions on a report it makes from the bundled recordings (``VSS_REPORT_SCREENSHOT=
docs/report.png`` has it save the screenshot). Needs Debian's ``chromium`` and
``chromium-driver`` (``scripts/browser_deps.sh``) and Selenium (the venv).
"""
from __future__ import annotations

import argparse
import base64
import io
from pathlib import Path
import shutil
import sys
import time

WIDTH = 1100      # [CSS px] browser window width for the checks and the screenshot
HEIGHT = 900      # [CSS px] window height (the screenshot takes the whole page)


def chromium() -> tuple[str, str]:
    """Paths of the Chromium binary and its driver; RuntimeError naming what is missing."""
    binary = shutil.which('chromium') or shutil.which('chromium-browser')
    driver = shutil.which('chromedriver') or (
        '/usr/bin/chromedriver' if Path('/usr/bin/chromedriver').exists() else None)
    missing = [n for n, p in (('chromium', binary), ('chromium-driver', driver)) if not p]
    if missing:
        raise RuntimeError(f'{" and ".join(missing)} not installed '
                           '(bash scripts/browser_deps.sh installs them)')
    return binary, driver


def browser(width: int = WIDTH, height: int = HEIGHT):
    """A headless Chromium driven by Selenium that keeps the page's console messages.

    Selenium is given the driver's path, so it does not try to download one."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    binary, driver = chromium()
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for arg in ('--headless=new', '--no-sandbox', '--disable-dev-shm-usage', '--disable-gpu',
                f'--window-size={width},{height}', '--hide-scrollbars',
                '--force-device-scale-factor=1'):
        opts.add_argument(arg)
    opts.set_capability('goog:loggingPrefs', {'browser': 'ALL'})
    return webdriver.Chrome(service=Service(executable_path=driver), options=opts)


def load(driver, index: Path, timeout: float = 30.0) -> dict:
    """Open ``index`` and wait until it and its images are loaded.

    Returns {'images': [{'src', 'alt', 'naturalWidth', 'naturalHeight'}], 'text': the
    page's visible text, 'title': the document title, 'console': the console messages
    [{'level', 'message'}] logged while loading}."""
    driver.get_log('browser')   # drop what an earlier page logged
    driver.get(Path(index).resolve().as_uri())
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        done = driver.execute_script(
            "return document.readyState === 'complete' && "
            'Array.from(document.images).every(i => i.complete);')
        if done:
            break
        time.sleep(0.1)
    images = driver.execute_script(
        'return Array.from(document.images).map(i => ({src: i.getAttribute("src"), '
        'alt: i.alt, naturalWidth: i.naturalWidth, naturalHeight: i.naturalHeight}));')
    return {'images': images, 'text': driver.find_element('tag name', 'body').text,
            'title': driver.title, 'console': driver.get_log('browser')}


def problems(state: dict) -> list[str]:
    """What is wrong with a loaded page: images that did not decode or have no alt text,
    console errors."""
    out = [f'image {i["src"]} did not decode' for i in state['images']
           if not i['naturalWidth'] > 0]
    out += [f'image {i["src"]} has no alt text' for i in state['images'] if not i['alt']]
    out += [f'console {m["level"]}: {m["message"]}' for m in state['console']
            if m['level'] == 'SEVERE']
    if not state['images']:
        out.append('no images on the page')
    return out


def screenshot(driver, path: Path, colours: int = 256) -> Path:
    """Save the whole page (not only the window) as a PNG of ``colours`` colours."""
    from PIL import Image
    size = driver.execute_cdp_cmd('Page.getLayoutMetrics', {})['cssContentSize']
    shot = driver.execute_cdp_cmd('Page.captureScreenshot', {
        'format': 'png', 'captureBeyondViewport': True,
        'clip': {'x': 0, 'y': 0, 'width': size['width'], 'height': size['height'],
                 'scale': 1}})
    img = Image.open(io.BytesIO(base64.b64decode(shot['data']))).convert('RGB')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.quantize(colors=colours, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('report', type=Path, help='report directory (holds index.html)')
    ap.add_argument('--screenshot', type=Path, default=None, metavar='PATH',
                    help='save the whole page as a PNG here (e.g. docs/report.png)')
    args = ap.parse_args(argv)
    index = args.report / 'index.html' if args.report.is_dir() else args.report
    if not index.exists():
        print(f'report_screenshot: {index} does not exist: run vss analyze ... --report '
              f'{args.report} first', file=sys.stderr)
        return 2
    driver = browser()
    try:
        state = load(driver, index)
        bad = problems(state)
        for p in bad:
            print(f'report_screenshot: {p}', file=sys.stderr)
        if args.screenshot:
            out = screenshot(driver, args.screenshot)
            print(f'wrote {out} ({out.stat().st_size / 1024:.0f} kB)')
    finally:
        driver.quit()
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
