"""The FastAPI control surface: one router per file, mounted by `create_app`."""

from server.api.app import create_app

__all__ = ["create_app"]
