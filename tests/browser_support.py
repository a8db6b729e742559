"""Headless Debian Chromium driven by Playwright, for the web console's browser tests: the
module-scoped `browser` fixture (conftest.py makes it every module's) and `new_page`. Playwright is
imported only when a test asks for a browser: a module that needs it skips itself without it."""
from __future__ import annotations

import pytest

CHROMIUM = "/usr/bin/chromium"
STEP_MS = 30_000     # any one page action or wait (generous: the machine is shared)


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], headless=True)
        yield b
        b.close()


def new_page(browser, **context_options):
    """(context, page): a fresh browser context (`context_options`: Playwright's, e.g. viewport) and
    its page, every page action and wait bounded by STEP_MS. Close the context when done."""
    context = browser.new_context(**context_options)
    pg = context.new_page()
    pg.set_default_timeout(STEP_MS)
    return context, pg
