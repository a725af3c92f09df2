"""deploy/zenoh/make_acl.py as a module, for the tests that generate an ACL (it is a stdlib-only
script beside the zenoh configs, not a package)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

MAKE_ACL = Path(__file__).resolve().parents[2] / "deploy" / "zenoh" / "make_acl.py"


def load_make_acl() -> Any:
    spec = importlib.util.spec_from_file_location("make_acl", MAKE_ACL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
