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
# the stream compressions a DRN file may come in (Storm writes gzip and xz by the file's
# extension, and reads any by its content): extension -> the stream's first bytes
COMPRESSIONS = {".gz": b"\x1f\x8b", ".xz": b"\xfd7zXZ\x00", ".bz2": b"BZh"}


def read_text(path: Path, compressed: bool = False) -> str:
    """The file's text (UTF-8; a byte-order mark is accepted), refusing what is not a regular
    file of at most :data:`MAX_FILE_BYTES`. With ``compressed``, a file that starts as a
    stream of one of :data:`COMPRESSIONS` is decompressed first (to at most
    :data:`MAX_FILE_BYTES`), whatever its name."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ModelError(path, "", "is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise ModelError(path, "", "is not a regular file (a device, FIFO or socket)")
        if info.st_size > MAX_FILE_BYTES:
            raise ModelError(path, "", f"is {info.st_size} bytes; rtplan reads files of at "
                             f"most {MAX_FILE_BYTES} bytes")
        extension = _compression(path) if compressed else None
        # utf-8-sig: a BOM that an editor added is accepted, as in the CSV reader
        if extension is None:
            return path.read_text(encoding="utf-8-sig")
        return _decompressed(path, extension).decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(path, "", f"cannot read the file ({exc.__class__.__name__}: "
                         f"{getattr(exc, 'strerror', None) or exc})") from None


def _codec(extension: str):
    """``(open, compress)`` of the compression of ``extension`` (its module imported only
    where a file is compressed)."""
    import bz2
    import gzip
    import lzma
    # gzip's header would carry the time of writing: 0, so that one model gives one file
    return {".gz": (gzip.open, lambda data: gzip.compress(data, mtime=0)),
            ".xz": (lzma.open, lzma.compress), ".bz2": (bz2.open, bz2.compress)}[extension]


def _compression(path: Path) -> str | None:
    """The extension of the compression ``path`` starts as (None: not compressed)."""
    with path.open("rb") as stream:
        head = stream.read(max(len(start) for start in COMPRESSIONS.values()))
    return next((ext for ext, start in COMPRESSIONS.items() if head.startswith(start)), None)


def _decompressed(path: Path, extension: str) -> bytes:
    """The bytes of the compressed file ``path``, refused beyond :data:`MAX_FILE_BYTES` (one
    byte more is read, so that a small file that expands without end is not read whole)."""
    import lzma
    import zlib
    try:
        with _codec(extension)[0](path, "rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except (OSError, EOFError, lzma.LZMAError, zlib.error) as exc:   # damaged, or cut short
        raise ModelError(path, "", f"cannot decompress the file ({exc.__class__.__name__}: "
                         f"{exc})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ModelError(path, "", f"decompresses to more than {MAX_FILE_BYTES} bytes; rtplan "
                         f"reads files of at most {MAX_FILE_BYTES} bytes")
    return data


def encoded(path: Path, text: str) -> bytes:
    """``text`` as the file ``path`` is written: UTF-8, compressed where its extension is one
    of :data:`COMPRESSIONS` (as Storm writes ``model.drn.gz``)."""
    data = text.encode()
    return _codec(path.suffix)[1](data) if path.suffix in COMPRESSIONS else data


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
