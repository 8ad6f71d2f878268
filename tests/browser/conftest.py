"""Real-browser tests of the explorer page (``make test-browser``).

They drive the generated page in the system's headless Chromium through Playwright
for Python (never a downloaded browser: ``executable_path`` is the system binary).
They run only when the environment variable ``DEXPLAN_BROWSER`` is ``1`` (the make
target sets it), so that a plain ``pytest`` from the repository root, which collects
``tests/``, skips this folder without needing Chromium or Playwright.

Environment:

- ``DEXPLAN_BROWSER=1``: run these tests.
- ``DEXPLAN_CHROMIUM``: the Chromium binary (default ``/usr/bin/chromium``).
- ``DEXPLAN_SCREENSHOTS``: where screenshots go (default ``build/screenshots``).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

ENABLED = os.environ.get("DEXPLAN_BROWSER") == "1"

# Not collected at all unless enabled: no import of playwright, no Chromium needed.
collect_ignore_glob = [] if ENABLED else ["test_*.py"]

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("DEXPLAN_CHROMIUM", "/usr/bin/chromium")
SCREENSHOTS = Path(os.environ.get("DEXPLAN_SCREENSHOTS", REPO / "build" / "screenshots"))

#: Chromium switches: headless, no sandbox (root in CI), and nothing that talks to the
#: network by itself (the page must not need it; any request is recorded and refused).
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
)
VIEWPORT = {"width": 1600, "height": 1000}


@dataclass
class Browser:
    """An open page of the explorer and what it reported."""

    page: Any
    url: str
    console: list[tuple[str, str]] = field(default_factory=list)
    blocked: list[str] = field(default_factory=list)

    def errors(self) -> list[tuple[str, str]]:
        """Console errors and uncaught exceptions."""
        return [(t, m) for t, m in self.console if t in ("error", "pageerror")]

    def shot(self, name: str) -> Path:
        """Save a screenshot of the viewport as SCREENSHOTS/name.png."""
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        path = SCREENSHOTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return path


@pytest.fixture(scope="session")
def chromium() -> str:
    """The system Chromium (installed by tools/install-chromium.sh)."""
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        found = shutil.which("chromium")
        if found is None:
            pytest.fail(
                f"no Chromium at {CHROMIUM}: run tools/install-chromium.sh "
                "(or set DEXPLAN_CHROMIUM)"
            )
        return found
    return CHROMIUM


@pytest.fixture(scope="session")
def playwright_instance() -> Iterator[Any]:
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        yield pw


@pytest.fixture(scope="session")
def context(
    playwright_instance: Any, chromium: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Any]:
    """A Chromium with a fresh user data directory."""
    ctx = playwright_instance.chromium.launch_persistent_context(
        str(tmp_path_factory.mktemp("chromium-profile")),
        executable_path=chromium,
        headless=True,
        args=list(CHROMIUM_ARGS),
        viewport=VIEWPORT,
    )
    yield ctx
    ctx.close()


def open_page(context: Any, html: Path) -> Browser:
    """Open ``html`` (file:// URL) in a new tab; wait until the app says it is ready."""
    page = context.new_page()
    b = Browser(page=page, url=html.resolve().as_uri())

    def route(r: Any) -> None:
        if r.request.url.startswith("file://"):
            r.continue_()
        else:
            b.blocked.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.on("console", lambda m: b.console.append((m.type, m.text)))
    page.on("pageerror", lambda e: b.console.append(("pageerror", str(e))))
    page.goto(b.url)
    page.wait_for_selector("body[data-ready='1']", timeout=60_000)
    return b


@pytest.fixture(scope="session")
def open_explorer() -> Any:
    """:func:`open_page` as a fixture (test modules here cannot import this conftest)."""
    return open_page
