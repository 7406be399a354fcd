"""The one exception type for faults a user can cause."""

from __future__ import annotations


class ModelError(Exception):
    """A fault in user input: a model file, a model name, a command-line value.

    Carries where the fault is (``source``: a file path or an option name), which entry of it
    (``entry``: a dotted TOML key, a CSV line, ...) and what is wrong (``fault``). The CLI prints
    ``str(error)`` as one line and exits with code 2; everything else that raises is a bug.
    """

    def __init__(self, source: str, entry: str, fault: str):
        self.source = str(source)
        self.entry = str(entry)
        self.fault = " ".join(str(fault).split())  # one line, whatever the fault text held
        super().__init__(f"{self.source}: {self.entry}: {self.fault}" if self.entry
                         else f"{self.source}: {self.fault}")
