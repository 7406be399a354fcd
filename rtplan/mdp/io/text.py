"""Reading a text file a user names (a model file, a DRN file): a regular file of sensible size,
or a one-line :class:`~rtplan.mdp.errors.ModelError` (a folder, a device, a FIFO would hang or fill
memory)."""

from __future__ import annotations

import re
import stat
from pathlib import Path
from typing import Any

from ..errors import ModelError

MAX_FILE_BYTES = 1 << 30     # 1 GiB: a model of 10^6 states as DRN is a few hundred MB


def read_text(path: Path) -> str:
    """The file's text (UTF-8; a byte-order mark is accepted), refusing what is not a regular
    file of at most :data:`MAX_FILE_BYTES`."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ModelError(path, "", "is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise ModelError(path, "", "is not a regular file (a device, FIFO or socket)")
        if info.st_size > MAX_FILE_BYTES:
            raise ModelError(path, "", f"is {info.st_size} bytes; rtplan reads files of at "
                             f"most {MAX_FILE_BYTES} bytes")
        # utf-8-sig: a BOM that an editor added is accepted, as in the CSV reader
        return path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(path, "", f"cannot read the file ({exc.__class__.__name__}: "
                         f"{getattr(exc, 'strerror', None) or exc})") from None


_TOML_WHERE = re.compile(r"\s*\((at line (\d+), column (\d+)|at end of document)\)$")


def parse_toml(path: Path, text: str, hint: str = "") -> dict[str, Any]:
    """The TOML ``text`` of the file ``path``; a syntax fault is a :class:`ModelError`
    naming the line and column (``hint`` is added to its message)."""
    import tomllib
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = _TOML_WHERE.search(message)
        entry = ""
        if where is not None:
            message = message[:where.start()]
            entry = (f"line {where.group(2)}, column {where.group(3)}" if where.group(2)
                     else f"line {text.count(chr(10)) + 1}")
        raise ModelError(path, entry, f"not valid TOML ({message}){hint}") from None


def read_format(path: str | Path, fmt: str, version: int, refused: str = "") -> dict[str, Any]:
    """A JSON file of one of rtplan's own formats (``{"format": fmt, "version": version,
    ...}``): its data, or a one-line :class:`ModelError` naming the JSON's line and column,
    the format (``refused`` says what else the file is not) or the version."""
    import json
    try:
        data = json.loads(read_text(Path(path)))
    except json.JSONDecodeError as exc:
        raise ModelError(path, f"line {exc.lineno}, column {exc.colno}",
                         f"not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ModelError(path, "format", f"is not an rtplan {fmt.removeprefix('rtplan-')} "
                         f"file (\"format\": \"{fmt}\"){refused}")
    if data.get("version") != version:
        raise ModelError(path, "version", f"must be {version}")
    return data


def format_of(path: str | Path) -> str | None:
    """The ``"format"`` a JSON file names (None: not such a file, or not one to read)."""
    import json
    try:
        data = json.loads(read_text(Path(path)))
    except (ModelError, json.JSONDecodeError):
        return None
    return data.get("format") if isinstance(data, dict) else None
