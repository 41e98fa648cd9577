"""The report of ``vss analyze`` as a user sees it: a real analysis of the bundled recordings
(``data/``: 0.010 rad of backlash hidden at Kvsa 200, 400, 800, wall 1000 N/m), its
``index.html`` opened in headless Chromium through Selenium.

Checked in the browser: every image decodes and has an alt text, nothing is loaded from
outside the report's directory, the cause and its parameter (rounded, with unit and
interval) are on the page, the console logged no error. ``VSS_REPORT_SCREENSHOT=PATH``
(relative to the checkout, e.g. ``docs/report.png``) also saves the whole page there.
Skips when the browser cannot be installed (``scripts/browser_deps.sh``: not root and no
sudo, or apt or pip failing).
"""
import importlib.util
import json
import os
from pathlib import Path
import re
import subprocess

from conftest import vss
import pytest

ROOT = Path(__file__).resolve().parent.parent
BAGS = [ROOT / 'data' / f'backlash_kvsa{k}' for k in (200, 400, 800)]
HIDDEN_WIDTH = 0.010   # [rad] the play the bundled recordings hide (data/README.md)
pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def chrome():
    """scripts/report_screenshot.py as a module, once Chromium and Selenium are there."""
    res = subprocess.run(['bash', 'scripts/browser_deps.sh'], cwd=ROOT,
                         capture_output=True, text=True, timeout=1800)
    if res.returncode != 0:
        why = (res.stderr.strip() or res.stdout.strip() or 'no output').splitlines()[-1]
        pytest.skip(f'no browser: scripts/browser_deps.sh failed ({why})')
    spec = importlib.util.spec_from_file_location('report_screenshot',
                                                  ROOT / 'scripts' / 'report_screenshot.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    try:
        mod.chromium()
    except RuntimeError as e:
        pytest.skip(f'no browser: {e}')
    return mod


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    """(JSON, report directory) of ``vss analyze`` on the bundled recordings."""
    out = tmp_path_factory.mktemp('analysis')
    vss('analyze', *BAGS, '--wall-stiffness', 1000, '--json', out / 'a.json',
        '--report', out / 'report')
    return json.loads((out / 'a.json').read_text()), out / 'report'


@pytest.fixture(scope='module')
def driver(chrome):
    d = chrome.browser()
    yield d
    d.quit()


@pytest.fixture(scope='module')
def page(chrome, driver, report):
    """What the browser shows of the report (``report_screenshot.load``)."""
    _, folder = report
    state = chrome.load(driver, folder / 'index.html')
    # what the page refers to, resolved by the browser (file:// loads are not timed)
    state['resources'] = driver.execute_script(
        "return Array.from(document.querySelectorAll('[src], link[href]'))"
        '.map(e => e.src || e.href);')
    target = os.environ.get('VSS_REPORT_SCREENSHOT')
    if target:
        path = chrome.screenshot(driver, ROOT / target)
        print(f'wrote {path} ({path.stat().st_size / 1024:.0f} kB)')
    return state


def test_every_image_decodes_has_an_alt_text_and_is_a_file_of_the_report(page, report):
    _, folder = report
    images = page['images']
    assert {i['src'] for i in images} >= {'residuals.png', 'kw_vs_kvsa.png'}
    for i in images:
        assert i['naturalWidth'] > 0 and i['naturalHeight'] > 0, i
        assert len(i['alt']) > 20, i
        assert (folder / i['src']).is_file(), i
    local = folder.resolve().as_uri() + '/'
    outside = [r for r in page['resources'] if not r.startswith((local, 'data:'))]
    assert len(page['resources']) >= len(images) and outside == [], page['resources']


def test_the_cause_and_its_parameter_are_on_the_page(page, report):
    j, _ = report
    text = page['text']
    assert j['cause'] == 'backlash'
    assert 'What the simulation gets wrong: backlash' in text and 'backlash' in page['title']
    m = re.search(r'width = (\d\.\d+) rad \[(\d\.\d+), (\d\.\d+)\]', text)
    assert m, text
    value, low, high = map(float, m.groups())
    places = len(m.group(1).split('.')[1])
    assert value == pytest.approx(j['parameters']['width'], abs=0.51 * 10 ** -places)
    lo95, hi95 = j['parameter_intervals']['backlash']['width']
    assert low == pytest.approx(lo95, abs=0.51 * 10 ** -places)
    assert high == pytest.approx(hi95, abs=0.51 * 10 ** -places)
    assert low < HIDDEN_WIDTH < high           # the interval holds the hidden play
    assert 3 <= places <= 6                    # rounded to the interval, not 16 digits
    # the gain in encoder steps and the Kw error, as the header's numbers
    step = j['noise_floor_rms'] * 12 ** 0.5
    nominal, extended = (j['residual_rms'][k] / step for k in ('nominal', 'extended'))
    assert f'{nominal:.2f} → {extended:.2f} steps' in text
    assert f'{100 * j["gain"]["kw_error_nominal"]:.1f} % → ' in text
    # candidates at their "off" value read as not found; no repr or noise digits
    assert re.search(r'coulomb friction\s+torque = 0 Nm \(not found\)', text), text
    assert '{' not in text and not re.search(r'\de-\d', text)


def test_the_browser_console_logged_no_error(page):
    assert [m for m in page['console'] if m['level'] == 'SEVERE'] == []


def test_the_checks_see_a_broken_page(chrome, driver, tmp_path):
    """The checks above would fail on a page with a missing image and a script error."""
    (tmp_path / 'index.html').write_text(
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>broken</title>'
        '</head><body><img src="missing.png" alt="a plot that is not there">'
        '<script>undefined_function();</script></body></html>')
    state = chrome.load(driver, tmp_path / 'index.html')
    bad = chrome.problems(state)
    assert any('missing.png did not decode' in b for b in bad), bad
    assert any(b.startswith('console SEVERE') and 'undefined_function' in b for b in bad), bad
