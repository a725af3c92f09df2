"""A small thread-safe event bus feeding the `/events` server-sent-event streams.

Zenoh callbacks and worker threads publish; each subscriber is one HTTP stream on the asyncio
loop. A subscriber holds a bounded deque (a slow browser loses its oldest events, never slows the
server) and is woken through its loop only when its deque goes from empty to non-empty: no stream
polls, so idle streams cost nothing and a burst costs one wake-up per stream. The number of
subscribers is capped: past it `subscribe` raises `TooManySubscribers` (the route answers 503).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import threading
import weakref
from typing import Any

EVENT_BUFFER = 256


class TooManySubscribers(Exception):
    """Every event-stream slot is taken."""


class EventSubscription:
    """One `/events` client: a bounded deque, drained on its own asyncio loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop, maxlen: int = EVENT_BUFFER) -> None:
        self._events: collections.deque[tuple[str, dict[str, Any]]] = collections.deque(
            maxlen=maxlen
        )
        self._lock = threading.Lock()
        self._loop = loop
        self._ready = asyncio.Event()  # only touched on `loop`
        self.closed = False

    def push(self, kind: str, data: dict[str, Any]) -> None:
        with self._lock:
            wake = not self._events
            self._events.append((kind, data))
        if wake:
            self._wake()

    def close(self) -> None:
        """End the stream (server shutting down): the waiting `next_events` returns at once."""
        self.closed = True
        self._wake()

    def _wake(self) -> None:
        with contextlib.suppress(RuntimeError):  # a closed loop: the stream is gone anyway
            self._loop.call_soon_threadsafe(self._ready.set)

    async def next_events(self, timeout: float) -> list[tuple[str, dict[str, Any]]]:
        """The events queued so far, waiting up to `timeout` s for the first (may be empty)."""
        if not self._events and not self.closed:
            with contextlib.suppress(TimeoutError):  # a quiet stream: the caller sends a ping
                await asyncio.wait_for(self._ready.wait(), timeout)
        self._ready.clear()
        with self._lock:
            events = list(self._events)
            self._events.clear()
        return events


class EventBus:
    """Fan-out of (kind, data) events to at most `max_subscribers` streams."""

    def __init__(self, max_subscribers: int = 32) -> None:
        self.max_subscribers = max_subscribers
        self._lock = threading.Lock()
        # Weak: a stream whose generator never started (the client left before the response
        # began) never reaches its `finally` to unsubscribe; its subscription then goes with it
        # instead of holding one of the capped slots for good.
        self._subscribers: weakref.WeakSet[EventSubscription] = weakref.WeakSet()

    def subscribe(self, loop: asyncio.AbstractEventLoop) -> EventSubscription:
        with self._lock:
            if len(self._subscribers) >= self.max_subscribers:
                raise TooManySubscribers(
                    f"all {self.max_subscribers} event streams are in use; retry later"
                )
            sub = EventSubscription(loop)
            self._subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: EventSubscription) -> None:
        with self._lock:
            self._subscribers.discard(sub)

    def count(self) -> int:
        with self._lock:
            return len(self._subscribers)

    def publish(self, kind: str, data: dict[str, Any]) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for sub in subscribers:
            sub.push(kind, data)

    def close_all(self) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for sub in subscribers:
            sub.close()
