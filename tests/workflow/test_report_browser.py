"""The report page in a real browser: headless Chromium (Debian's package) driven by Playwright.

The page of a mixed batch (accepted, rejected and failed trials) is loaded once for the
module; the tests read it as a technician would: no console errors, the failed trial
named in the problems, a sorting click that orders the rows, every image decoded, and
a screenshot with something on it. Skipped, with the reason, only where no Chromium
can be had (``.ci/run`` installs Debian's ``chromium`` where it is missing).
Playwright's own browser downloads are never used: it launches the system's Chromium.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.settings import load_settings
from pipeline.workflow.run import run_batch

pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"
BROKEN_ID = "S2013_T001_broken"
# what the browser said and asked for while loading the page (the module's one page)
LOADING: dict[str, list[str]] = {}
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _chromium() -> str:
    explicit = os.environ.get("GROUNDRUN_CHROMIUM")
    if explicit:
        return explicit
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip(
        "no Chromium on this machine: install Debian's package (`apt-get install chromium`, "
        "as .ci/run does) or name one in GROUNDRUN_CHROMIUM"
    )


@pytest.fixture(scope="module")
def mixed_results(tmp_path_factory) -> Path:
    """Two example trials (one rejected by a strict phase-shift limit) and a broken copy."""
    root = tmp_path_factory.mktemp("trials")
    for name in ("S2013_T001", "S2013_T002"):
        shutil.copytree(EXAMPLES / name, root / name)
    broken = root / "broken"
    shutil.copytree(EXAMPLES / "S2013_T001", broken)
    spec = json.loads((broken / "trial.json").read_text())
    spec["trial_id"] = BROKEN_ID
    (broken / "trial.json").write_text(json.dumps(spec))
    force = broken / "force" / "plates.lvm"
    force.write_bytes(force.read_bytes()[:3000])  # cut short, as by a full disk
    # S2013_T002's Ep–Ek phase shift is 3.6°: a 2° limit rejects it, T001 (0°) passes
    settings = load_settings().with_overrides({"criteria": {"max_phase_shift_deg": 2.0}})
    out = tmp_path_factory.mktemp("results")
    run_batch(root, out, settings=settings, backend="serial", progress=False)
    return out


@pytest.fixture(scope="module")
def browser():
    executable = _chromium()
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright (the test extra) is not installed"
    )
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, headless=True)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def page(browser, mixed_results):
    """The report loaded once; what the browser said while loading it."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    messages: list[str] = []
    requests: list[str] = []
    page.on(
        "console",
        lambda m: (
            messages.append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None
        ),
    )
    page.on("pageerror", lambda error: messages.append(f"page error: {error}"))
    page.on("request", lambda request: requests.append(request.url))
    page.goto((mixed_results / "report.html").as_uri(), wait_until="load")
    LOADING["messages"], LOADING["requests"] = messages, requests
    yield page
    page.close()


def test_page_loads_without_console_errors_or_requests(page, mixed_results):
    assert page.title().startswith("groundrun report")
    assert LOADING["messages"] == []
    own = (mixed_results / "report.html").as_uri()
    fetched = [url for url in LOADING["requests"] if url != own and not url.startswith("data:")]
    assert fetched == []


def test_problem_list_names_the_failed_trial_and_its_error(page, mixed_results):
    failed = pd.read_csv(mixed_results / "failed.csv")
    assert list(failed["trial_id"]) == [BROKEN_ID]
    problems = page.locator("#problems-failed + ul").inner_text()
    assert BROKEN_ID in problems
    assert failed["error"].iloc[0] in problems  # the one-line error, whole
    rejected = page.locator("#problems-rejected + ul").inner_text()
    assert "S2013_T002" in rejected and "phase_shift" in rejected


def _column_of(page, header: str) -> int:
    headers = page.locator("#trials-table thead th").all_inner_texts()
    return [h.strip() for h in headers].index(header)


def _trial_order(page) -> list[str]:
    return page.eval_on_selector_all(
        "#trials-table tbody tr", "rows => rows.map(r => r.dataset.trial)"
    )


def test_clicking_a_header_sorts_the_trials_and_again_reverses(page, mixed_results):
    trials = pd.read_csv(mixed_results / "trials.csv")
    by_stiffness = list(trials.sort_values("k_hat_mean")["trial_id"])
    column = _column_of(page, "k̂")
    button = page.locator("#trials-table thead th button").nth(column)
    button.click()
    assert _trial_order(page) == [*by_stiffness, BROKEN_ID]  # a failed trial has none: last
    button.click()
    assert _trial_order(page) == [*by_stiffness[::-1], BROKEN_ID]
    page.locator("#trials-table thead th button").nth(_column_of(page, "trial")).click()
    assert _trial_order(page) == sorted([*trials["trial_id"], BROKEN_ID])


def test_typing_in_the_filter_keeps_only_the_matching_trials(page):
    page.fill("#trials-filter", "failed")
    visible = page.eval_on_selector_all(
        "#trials-table tbody tr", "rows => rows.filter(r => !r.hidden).map(r => r.dataset.trial)"
    )
    assert visible == [BROKEN_ID]
    page.fill("#trials-filter", "")
    assert page.locator("#trials-table tbody tr:not([hidden])").count() == 3


def _scroll_to_and_decode(page, index: int) -> None:
    # the page gives an image its data only once it nears the viewport: wait for that
    image = page.locator("img").nth(index)
    image.scroll_into_view_if_needed()
    page.wait_for_function("i => document.images[i].hasAttribute('src')", arg=index)
    image.evaluate("img => img.decode()")


def test_every_image_decodes_once_scrolled_to(page, mixed_results):
    figures = sorted(p for p in (mixed_results / "figures").rglob("*.png"))
    images = page.locator("img")
    assert images.count() == len(figures) == 4  # two check figures, overlay, Fig. 2A
    for i in range(images.count()):
        _scroll_to_and_decode(page, i)
    widths = page.eval_on_selector_all("img", "images => images.map(i => i.naturalWidth)")
    assert all(width > 0 for width in widths)


def test_screenshot_of_the_page_and_of_a_figure_is_not_blank(page):
    from PIL import Image

    page.evaluate("window.scrollTo(0, 0)")
    top = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("L"), dtype=float)
    assert top.std() > 20  # text and counts on white, not one colour
    figure = page.locator("article img").first
    _scroll_to_and_decode(page, 0)  # the first image is the first trial's check figure
    shot = np.asarray(Image.open(io.BytesIO(figure.screenshot())).convert("RGB"), dtype=float)
    assert shot.std() > 20 and len(np.unique(shot.reshape(-1, 3), axis=0)) > 8
