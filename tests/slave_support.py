"""A stand-in for pythonfmu's Fmi2Slave that records what a SlaveCore logs, as the master's
printf-like logger would print it."""
from __future__ import annotations

import ctypes

LIBC = ctypes.CDLL(None)


def printed(format_text: str) -> str:
    """What C's printf makes of `format_text` with no arguments (only safe for formats
    without conversions, which is what printf_safe must produce)."""
    buffer = ctypes.create_string_buffer(4096)
    LIBC.snprintf(buffer, len(buffer), format_text.encode("utf-8"))
    return buffer.value.decode("utf-8")


class RecordingSlave:
    """Stands in for pythonfmu's Fmi2Slave: records what SlaveCore logs."""

    def __init__(self):
        self.messages: list[tuple[str, str, str]] = []

    def log(self, message, status, category=None):
        self.messages.append((status.name, category, message))

    def texts(self) -> list[str]:
        return [printed(message) for _, _, message in self.messages]
