"""Drive Lichtblick in headless Chromium and write down what each panel shows.

Runs in the tool's own virtual environment (Playwright and Pillow, requirements.txt beside
it; lichtblick.py writes the job and reads the result):

    python browse.py JOB.json RESULT.json

The job names the app's URL, the panels, the shots (a sim time to seek to, or a wait for a live
view), the Chromium binary and the output folder. For every shot the result holds the console's
messages, a screenshot of the layout and one per panel, each panel's visible text, each plot's
data as the panel itself exports it (its "Download plot data as CSV"), and the 3D panel's
distinct colours. Judging them is lichtblick.py's business.
"""

from __future__ import annotations

import csv
import io
import json
import sys
import time

from swarmlift.files import json_text

# headless Chromium renders WebGL through SwiftShader only with both (--use-gl is refused)
CHROMIUM_FLAGS = ['--use-angle=swiftshader', '--enable-unsafe-swiftshader',
                  '--no-sandbox', '--disable-dev-shm-usage', '--no-first-run']
VIEWPORT = {'width': 1600, 'height': 1000}
TIMEOUT_MS = 120_000   # a page's every wait: a busy 2-core machine renders slowly
# Every pause is the page's wait_for_timeout, never time.sleep: Playwright hands over the
# console's messages only while one of its calls runs, and each is stamped as it comes.


def panel_locator(page, panel_id: str):
    """Return the element that holds panel ``panel_id`` (Lichtblick's test id for it)."""
    return page.locator(f'[data-testid="panel-mouseenter-container {panel_id}"]')


def plot_csv(page, panel, timeout_ms: int) -> dict:
    """Export a plot's data through its context menu and summarise it."""
    canvas = panel.locator('canvas').first
    box = canvas.bounding_box()
    # right of the middle: clear of the legend, which sits at the top left
    canvas.click(button='right', position={'x': box['width'] * 0.75, 'y': box['height'] * 0.6})
    item = page.get_by_text('Download plot data as CSV')
    with page.expect_download(timeout=timeout_ms) as info:
        item.click()
    path = info.value.path()
    rows = list(csv.reader(io.StringIO(open(path, encoding='utf-8').read())))
    page.keyboard.press('Escape')
    series: dict[str, list[float]] = {}
    for row in rows[1:]:
        if len(row) < 5 or not row[2]:
            continue
        series.setdefault(row[3], []).append(float(row[2]))
    return {'rows': len(rows) - 1, 'header': rows[0] if rows else [],
            'series': {k: {'count': len(v), 'first': min(v), 'last': max(v)}
                       for k, v in series.items()}}


def plot_data(page, panel, cover: list | None, patience: float = 240.0) -> dict:
    """Export a plot's data, again every 10 s while it does not span ``cover`` [t0, t1] s.

    The app loads a remote bag in blocks, the plots last: a plot of a 80 s bag may reach 55 s
    after 40 s. ``patience`` wall s at most; the last export is what the judge sees.
    """
    deadline = time.monotonic() + patience
    while True:
        try:
            got = {'csv': plot_csv(page, panel, TIMEOUT_MS)}
        except Exception as exc:  # noqa: BLE001 - recorded: the judge fails a plot without data
            got = {'csv_error': f'{type(exc).__name__}: {exc}'[:500]}
        series = got.get('csv', {}).get('series', {})
        spans = cover is None or not series or all(
            s['first'] <= cover[0] and s['last'] >= cover[1] for s in series.values())
        if spans or time.monotonic() > deadline:
            got['waited_s'] = round(patience - (deadline - time.monotonic()), 1)
            return got
        page.wait_for_timeout(10_000)


def settings_errors(page, panel) -> list[str]:
    """Open a panel's settings and return the errors its settings tree marks.

    The app marks them with an error icon whose text is a tooltip: each icon is hovered in turn.
    """
    button = panel.locator('button[title="Settings"]')
    if button.count() == 0:
        return []
    button.first.click()
    page.wait_for_timeout(1000)
    found = []
    icons = page.locator('[data-testid="ErrorIcon"]')
    for i in range(icons.count()):
        icons.nth(i).hover()
        tip = page.locator('[role="tooltip"]')
        try:
            tip.first.wait_for(timeout=3000)
            found.append(tip.first.inner_text().strip())
        except Exception:  # noqa: BLE001 - an icon without a tooltip: say so rather than drop it
            found.append('(an error icon without text)')
        page.mouse.move(0, 0)
        page.wait_for_timeout(300)
    return found


def alerts(page) -> str:
    """Return the text of the app's Alerts tab (the data source's problems)."""
    tab = page.locator('[data-testid="alerts-left"]')
    if tab.count() == 0:
        return ''
    tab.first.click()
    page.wait_for_timeout(1000)
    text = page.locator('[data-testid="sidebar-left"]').first.inner_text()
    page.locator('[data-testid="panel-settings-left"]').first.click()
    return text[:4000]


def crop(layout_png: str, box: dict, path: str) -> None:
    """Cut a panel's picture out of the layout's: every panel at the same instant.

    One screenshot of a live page took 36-65 s beside a mission on 2 cores.
    """
    from PIL import Image
    with Image.open(layout_png) as img:
        img.crop((int(box['x']), int(box['y']), int(box['x'] + box['width']),
                  int(box['y'] + box['height']))).save(path)


def colours(path: str) -> int:
    """Return how many distinct colours (to 4 bits a channel) a PNG holds."""
    from PIL import Image
    with Image.open(path) as img:
        small = img.convert('RGB').reduce(2)
    return len({(r >> 4, g >> 4, b >> 4) for r, g, b in small.getdata()})


def live_time(run_dir: str | None) -> float | None:
    """Return a live mission's sim time as its launcher last reported it (None: no mission)."""
    try:
        with open(f'{run_dir}/status.json', encoding='utf-8') as f:
            return json.load(f).get('sim_time')
    except (OSError, ValueError, TypeError):
        return None


def live_until(page, run_dir: str, t: float, patience: float = 600.0) -> None:
    """Wait until a live mission's launcher reports sim time ``t`` (its status.json)."""
    deadline = time.monotonic() + patience
    while time.monotonic() < deadline:
        try:
            with open(f'{run_dir}/status.json', encoding='utf-8') as f:
                if json.load(f).get('sim_time', 0.0) >= t:
                    return
        except (OSError, ValueError):
            pass   # not written yet, or being replaced
        page.wait_for_timeout(200)
    raise TimeoutError(f'the mission did not reach t = {t} s in {patience} s')


def shoot(page, job: dict, shot: dict, messages: list) -> dict:
    """Take one shot: wait, seek or not, then the layout's and each panel's picture and text."""
    out, name = job['out'], shot['name']
    started = time.monotonic()
    first = len(messages)
    if shot.get('seek') is not None:
        page.goto(job['url'] + f"&time={shot['seek']}", wait_until='load')
    wait = shot['wait']
    if job.get('run_dir') and shot.get('sim_time') is not None:
        live_until(page, job['run_dir'], shot['sim_time'])
        # and no sooner than load_wait after the page was opened: the app must be up
        wait = max(wait, job['load_wait'] - (time.monotonic() - page.loaded_at))
    page.wait_for_timeout(1000 * wait)
    got = {'name': name, 'panels': {}, 'layout_png': f'{name}.png', 'started': started,
           'took_s': {}}
    got['sim_time_at_picture'] = live_time(job.get('run_dir'))
    t0 = time.monotonic()
    page.screenshot(path=f'{out}/{name}.png')
    got['took_s']['layout_picture'] = round(time.monotonic() - t0, 1)
    for pid, kind in job['panels'].items():
        panel = panel_locator(page, pid)
        entry: dict = {'kind': kind, 'found': panel.count() == 1}
        if entry['found']:
            png = f"{name}_{pid.replace('!', '_')}.png"
            crop(f'{out}/{name}.png', panel.bounding_box(), f'{out}/{png}')
            entry['png'] = png
            entry['text'] = panel.inner_text()[:4000]
            if kind == 'Plot':
                entry.update(plot_data(page, panel, shot.get('cover')))
            if kind == '3D':
                entry['colours'] = colours(f'{out}/{png}')
        got['panels'][pid] = entry
    got['took_s']['panels'] = round(time.monotonic() - t0, 1)
    for pid, entry in got['panels'].items():   # after every picture: this opens the sidebar
        if entry['found']:
            entry['settings_errors'] = settings_errors(page, panel_locator(page, pid))
    got['alerts'] = alerts(page)
    got['took_s']['all'] = round(time.monotonic() - t0, 1)
    got['console'] = messages[first:]
    return got


def main(argv: list[str]) -> int:
    """Run the job in argv[1] and write the result to argv[2]."""
    from playwright.sync_api import sync_playwright  # here: the rest imports without it
    job = json.loads(open(argv[1], encoding='utf-8').read())
    result: dict = {'shots': [], 'console': []}
    messages: list[dict] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=job['chromium'], headless=True,
                                     args=CHROMIUM_FLAGS)
        context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
        context.set_default_timeout(TIMEOUT_MS)

        def new_page():
            page = context.new_page()
            page.on('console', lambda m: messages.append(
                {'type': m.type, 'text': m.text[:2000], 'at': time.monotonic()}))
            page.on('pageerror', lambda e: messages.append(
                {'type': 'pageerror', 'text': str(e)[:2000], 'at': time.monotonic()}))
            return page

        page = None
        for shot in job['shots']:
            # a seek is a fresh page (a second load in the same page once hung its screenshot);
            # a live view is one page all along
            if page is None or shot.get('seek') is not None:
                if page is not None:
                    page.close()
                page = new_page()
                if shot.get('seek') is None:
                    page.goto(job['url'], wait_until='load')
                    page.loaded_at = time.monotonic()
            result['shots'].append(shoot(page, job, shot, messages))
            print(f"browse: shot {shot['name']} taken", file=sys.stderr, flush=True)
        browser.close()
    result['console'] = messages
    open(argv[2], 'w', encoding='utf-8').write(json_text(result, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
