"""A study's folder: what it has done, kept so that nothing is lost and nothing is done twice.

::

    DIR/study.sha256         the study's digest (study file + model files); a rerun must match
    DIR/parts/chunk-000012.csv   the rows of task 12, written whole (temporary file, rename)
                             the moment the task returns
    DIR/results.csv          every row in point order (results.parquet with --format
                             parquet), written when every task is done
    DIR/summary.md, DIR/*.png

A rerun of the same command computes only the tasks without a part. The parts are written by
the process that runs the study, not by the workers, so a worker that dies leaves nothing
behind, and the folder works the same with a cluster whose workers do not share it.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..mdp.errors import OptionError
from ..output.files import write_whole
from .study_file import Study

PARTS = "parts"
DIGEST = "study.sha256"
# the columns that hold text; every other one (but first.<state>) holds numbers
TEXT = ("analysis", "model", "reward", "error", "property", "top_knob", "top_direction",
        "min_margin_state")


class StudyFolder:
    """The folder ``--out DIR`` of ``study``, checked (and made) when constructed.

    Raises
    ------
    OptionError
        If the folder cannot be made or written, or holds another study's parts.
    """

    def __init__(self, path: str | Path, study: Study, option: str = "out"):
        self.path, self.study, self.option = Path(path), study, option
        self.parts = self.path / PARTS
        try:
            if self.path.exists() and not self.path.is_dir():
                raise OptionError(option, str(path), "is a file, not a folder")
            digest_file = self.path / DIGEST
            if digest_file.is_file():
                found = digest_file.read_text().strip()
                if found != study.digest:
                    raise OptionError(option, str(path), f"holds the parts of a different study "
                                      f"(or one whose study or model files changed since): "
                                      f"digest {found[:12]} there, {study.digest[:12]} now; "
                                      "use another folder, or remove this one to start over")
            self.parts.mkdir(parents=True, exist_ok=True)
            if not digest_file.is_file():
                write_whole(digest_file, (study.digest + "\n").encode(), durable=True)
            for stale in self.parts.glob(".*.tmp"):     # an interrupted write's leftovers
                stale.unlink()
        except OSError as exc:
            raise OptionError(option, str(path), f"cannot be used ({exc.strerror or exc})") \
                from None

    def part(self, chunk: int) -> Path:
        """Where task ``chunk``'s rows go."""
        return self.parts / f"chunk-{chunk:06d}.csv"

    def done(self, columns: list[str], rows_of) -> set[int]:
        """The tasks whose parts are written whole: the header ``columns`` and ``rows_of(c)``
        rows. A part that is not (a file edited or cut short by hand, or by a full disk on
        another system) is computed again."""
        out = set()
        for p in self.parts.glob("chunk-*.csv"):
            try:
                c = int(p.stem.split("-")[1])
            except ValueError:
                continue
            if 0 <= c < self.study.n_chunks and self._whole(p, columns, rows_of(c)):
                out.add(c)
        return out

    @staticmethod
    def _whole(path: Path, columns: list[str], rows: int) -> bool:
        try:
            with open(path, newline="", encoding="utf-8") as f:
                lines = list(csv.reader(f))
        except (OSError, UnicodeDecodeError, csv.Error):
            return False
        return bool(lines) and lines[0] == columns and len(lines) == rows + 1 and \
            all(len(line) == len(columns) for line in lines[1:])

    def write_part(self, chunk: int, rows: list[dict[str, Any]], columns: list[str]) -> None:
        """Write a task's rows as one file, whole or not at all."""
        try:
            write_whole(self.part(chunk), csv_text(rows, columns).encode(), durable=True)
        except OSError as exc:
            raise OptionError(self.option, str(self.path),
                              f"cannot write {self.part(chunk).name} ({exc.strerror or exc})") \
                from None

    def rows(self) -> Iterator[dict[str, Any]]:
        """Every part's rows, in task order, typed (numbers as numbers, empty as None)."""
        for c in range(self.study.n_chunks):
            with open(self.part(c), newline="", encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    yield typed(row)


def cell(value: Any) -> str:
    """A value as the CSV holds it: floats exactly (repr), empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def csv_text(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """The rows as CSV with a header line."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([cell(row.get(c)) for c in columns])
    return out.getvalue()


def typed(row: dict[str, str]) -> dict[str, Any]:
    """A CSV row back as values: the numeric columns and the numeric parameters as numbers."""
    out: dict[str, Any] = {}
    for key, text in row.items():
        if text == "":
            out[key] = None
        elif key == "feasible":
            out[key] = text == "true"
        elif key in TEXT or key.startswith("first."):
            out[key] = text
        else:
            out[key] = _number(text)
    return out


def _number(text: str) -> float | int:
    try:
        return int(text)
    except ValueError:
        return float(text)


def table_bytes(rows: list[dict[str, Any]], columns: list[str], fmt: str) -> bytes:
    """The results table as ``fmt`` ("parquet" or "csv")."""
    if fmt == "csv":
        return csv_text(rows, columns).encode()
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int} and kinds:
            arrays[c] = pa.array(values, type=pa.int64())
        elif kinds <= {int, float} and kinds:
            arrays[c] = pa.array([None if v is None else float(v) for v in values],
                                 type=pa.float64())
        elif kinds == {bool}:
            arrays[c] = pa.array(values, type=pa.bool_())
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in values],
                                 type=pa.string())
    sink = io.BytesIO()
    pq.write_table(pa.table(arrays), sink)
    return sink.getvalue()

