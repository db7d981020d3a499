"""A one-line progress bar on a terminal; silent otherwise (CI logs stay clean)."""
from __future__ import annotations

import sys


class Progress:
    WIDTH = 30

    def __init__(self, total: int, stream=None):
        self.total = total
        self.done = 0
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self._draw("")

    def __call__(self, result) -> None:
        self.done += 1
        self._draw(f"{result.case.id} {result.status}")

    def _draw(self, last: str) -> None:
        if not self.enabled:
            return
        filled = self.WIDTH * self.done // max(1, self.total)
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {last[:50]:<50}")
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()
