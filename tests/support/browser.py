"""Debian's headless Chromium for the page tests (driven through playwright's Python API)."""

from __future__ import annotations

import os

CHROMIUM = os.environ.get("DIFFUSELOCO_CHROMIUM", "/usr/bin/chromium")
# Root needs --no-sandbox; the network is closed, so nothing may phone home.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
