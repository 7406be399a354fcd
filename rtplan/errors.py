"""The one exception type for faults a user can cause, and its kind for option values."""

from __future__ import annotations

from pathlib import Path


class ModelError(Exception):
    """A fault in user input: a model file, a model name, a command-line value.

    Carries where the fault is (``source``: a file path or an option name), which entry of it
    (``entry``: a dotted TOML key, a CSV line, ...) and what is wrong (``fault``). The CLI prints
    ``str(error)`` as one line and exits with code 2; everything else that raises is a bug.
    """

    def __init__(self, source: str | Path, entry: str, fault: str):
        self.source = str(source)
        self.entry = str(entry)
        self.fault = " ".join(str(fault).split())  # one line, whatever the fault text held
        super().__init__(f"{self.source}: {self.entry}: {self.fault}" if self.entry
                         else f"{self.source}: {self.fault}")


class OptionError(ModelError):
    """A parameter value outside its domain, raised by the library function that takes it.

    ``option`` is the parameter's name as the library spells it (``epochs``, ``precision``),
    and the message names it so (``epochs: 0: must be at least 1``); the command line shows
    the same fault under its option's spelling (``--epochs``, :attr:`flag`), which
    :meth:`for_command_line` gives.
    """

    def __init__(self, option: str, value: object, fault: str):
        self.option = option
        self.value = _plain(value)
        super().__init__(option, self.value, fault)

    @property
    def flag(self) -> str:
        """The command-line spelling of the option."""
        return "--" + self.option.replace("_", "-")

    def for_command_line(self) -> str:
        """The message with the option as the command line spells it."""
        return str(ModelError(self.flag, self.value, self.fault))


class PropertyError(ModelError):
    """A property that does not parse, or asks what its model cannot answer.

    ``text`` is the property, ``column`` where in it the fault is (1-based) and ``reason``
    what is wrong; :meth:`located` places it in the file it came from.
    """

    def __init__(self, text: str, column: int, reason: str):
        self.text, self.column, self.reason = text, column, reason
        super().__init__("property", f"column {column}", f"{text!r}: {reason}")

    def located(self, source: str | Path, line: int, column: int) -> ModelError:
        """The fault in ``source``, whose ``line`` holds the property from ``column`` on."""
        return ModelError(source, f"line {line}, column {column + self.column - 1}",
                          f"{self.text!r}: {self.reason}")


def _plain(value: object) -> str:
    """A value as a user wrote it: numbers without numpy's wrappers, sequences space-separated."""
    if isinstance(value, list | tuple):
        return " ".join(_plain(v) for v in value)
    if hasattr(value, "item") and callable(value.item):
        value = value.item()         # a numpy scalar
    return str(value)


def check_int(option: str, value: int, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int in ``minimum .. maximum`` (an :class:`OptionError` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            as_int = int(value)
        except (TypeError, ValueError, OverflowError):
            raise OptionError(option, value, "must be a whole number") from None
        if as_int != value:
            raise OptionError(option, value, "must be a whole number")
        value = as_int
    if value < minimum:
        raise OptionError(option, value, f"must be at least {minimum}")
    if maximum is not None and value > maximum:
        raise OptionError(option, value, f"must be at most {maximum}")
    return value


def check_float(option: str, value: float, low: float | None = None, high: float | None = None,
                low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a finite float in the interval given (an :class:`OptionError` otherwise)."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise OptionError(option, value, "must be a number") from None
    if number != number or number in (float("inf"), float("-inf")):
        raise OptionError(option, value, "must be a finite number")
    if low is not None and (number < low or (low_open and number == low)):
        raise OptionError(option, value, f"must be {'above' if low_open else 'at least'} {low:g}")
    if high is not None and (number > high or (high_open and number == high)):
        raise OptionError(option, value, f"must be {'below' if high_open else 'at most'} {high:g}")
    return number
