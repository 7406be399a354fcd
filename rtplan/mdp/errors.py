"""The errors of rtplan, the engine's own (it imports nothing else of rtplan, so every layer
above raises these): :class:`ModelError`, the one type for faults a user can cause, with its
kinds :class:`OptionError` (a parameter value out of its domain) and :class:`PropertyError`
(a property that does not parse or cannot be answered), and :class:`SolverError` (a numerical
solver that failed: a bug or a limit, not the user's fault). ``check_int`` and
``check_float`` check a parameter's value."""

from __future__ import annotations

from pathlib import Path


class ModelError(Exception):
    """A fault in user input: a model file, a model name, a property, a parameter value.

    ``str()`` is one line, ``source: entry: fault``. Everything else that raises is a bug.

    Parameters
    ----------
    source : str or Path
        Where the fault is: a file path or a parameter's name.
    entry : str
        Which entry of it: a dotted TOML key, ``line 3, column 7``, ... ("" for none).
    fault : str
        What is wrong (made one line).
    """

    def __init__(self, source: str | Path, entry: str, fault: str):
        self.source = str(source)
        self.entry = str(entry)
        self.fault = " ".join(str(fault).split())  # one line, whatever the fault text held
        super().__init__(f"{self.source}: {self.entry}: {self.fault}" if self.entry
                         else f"{self.source}: {self.fault}")


class OptionError(ModelError):
    """A parameter value outside its domain, raised by the library function that takes it.

    The message names the parameter as the library spells it (``epochs: 0: must be at least
    1``), with the value as given.

    Parameters
    ----------
    option : str
        The parameter's name (``epochs``, ``precision``).
    value : object
        The value given.
    fault : str
        What is wrong with it.
    """

    def __init__(self, option: str, value: object, fault: str):
        self.option = option
        self.value = _plain(value)
        super().__init__(option, self.value, fault)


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


class SolverError(RuntimeError):
    """A numerical solver failed or returned an inaccurate answer."""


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
