"""The browser tests run in a real Chromium (Debian's package) driven by
Playwright; without either they are skipped, not failed, except where
``SARW_BROWSER_REQUIRED=1`` (``.ci/run`` sets it: there they must run)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

from sarw_testkit.browser import browser, skip_reason


# the package's tests share one browser; Playwright's sync API runs an event
# loop in this thread while it is open, so it is closed before other packages
# (their asyncio.run would find that loop running)
@pytest.fixture(scope="package")
def chromium() -> Iterator[Any]:
    why = skip_reason()
    if why is not None:
        if os.environ.get("SARW_BROWSER_REQUIRED") == "1":
            pytest.fail(f"the browser tests must run here: {why}")
        pytest.skip(why)
    with browser() as b:
        yield b
