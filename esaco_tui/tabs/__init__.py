"""One widget per tab of the app: `scenario`, `runs`, `board`. Each owns its part of the state
and its workers' messages; the app (esaco_tui/app.py) lays them out and joins them."""

from __future__ import annotations

import functools

from textual.css.query import NoMatches


def while_shown(handler):
    """A worker's message may arrive while the app is closing and the widgets are gone: then
    there is nothing to show. A missing widget at any other time is a bug and raises."""

    @functools.wraps(handler)
    def wrapper(self, *args, **kw):
        try:
            return handler(self, *args, **kw)
        except NoMatches:
            if not self.is_attached or self.app._exit or self.app._closing:
                return None
            raise

    return wrapper
