"""Fixtures of the web tests: one headless Chromium per test module."""

import pytest
from test_web_support import CHROMIUM_ARGS, chromium_path


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium driven by playwright (a missing chromium fails with how to get it:
    `.ci/run` installs it)."""
    from playwright.sync_api import sync_playwright  # the [test] extra

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        yield b
        b.close()
