"""The errors of the co-simulation master and its FMI binding (both raise them)."""
from __future__ import annotations


class MasterError(ValueError):
    """A set-up error of the master (bad connection, algebraic loop, missing capability)."""


class RunStopped(Exception):
    """The run cannot go on; ``reason`` says why (what was computed is kept)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason
