"""The cells of a log: the columns the robot uses, parsed block by block.

Each block of whole lines (:class:`~rassor_pin.io.log_file.TextBlock`) is parsed by numpy's
C parser (``np.loadtxt``, every column, so every row's field count is checked) and its used
columns appended to one array per signal (t, q, q̇, τ, flags) grown in place: memory is
bounded by the arrays read, with no Python object per row or cell. Only a block that does
not parse is checked line by line, to name the bad cell (column, 1-based data row, file
line, value) in a :class:`~rassor_pin.exceptions.LogError`; if the bad cells are all text in
ignored columns, only the used columns are read from then on (a note).
"""

from __future__ import annotations

import bisect
import csv
import io
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import LogError
from .log_file import LogSource, TextBlock, file_lines
from .log_format import TIME_COLUMN, LogColumns, ReadReport
from .log_header import LogLayout, check_header, parse_header, report_unknown_columns

MIN_ROWS = 3
"""Fewest data rows a log may have."""
GROWTH = 1.5
"""Factor by which the table's arrays grow when a block does not fit."""
CAPACITY_MARGIN = 1.02
"""Rows allocated for a plain file: its size over the first block's bytes per row, times
this (trimmed at the end, grown if the rows are shorter further on)."""


@dataclass(frozen=True)
class BlockSpan:
    """A block's data rows [row0, row0 + n_rows) on file lines [line0, line0 + n_lines)."""

    row0: int
    n_rows: int
    line0: int
    n_lines: int


@dataclass(eq=False)
class LogTable:
    """The used columns of a log as read, before any row is dropped: ``arrays`` ``"t"``
    (rows_read,), ``"q"``, ``"tau"`` (and ``"dq"``) (rows_read, N), ``"flags"`` (rows_read, F)
    (they become the log's when no row is dropped); ``spans`` locate the rows in the file."""

    path: Path
    layout: LogLayout
    arrays: dict[str, np.ndarray]
    header_line: int
    compressed: bool
    spans: list[BlockSpan] = field(default_factory=list)
    rows_read: int = 0

    @property
    def columns(self) -> LogColumns:
        return self.layout.columns

    def column(self, name: str) -> np.ndarray:
        """One used column (a view)."""
        for group, names in signal_groups(self.layout):
            if name in names:
                a = self.arrays[group]
                return a if a.ndim == 1 else a[:, names.index(name)]
        raise KeyError(name)

    def nonfinite_rows(self) -> np.ndarray:
        """Rows with a NaN or infinite cell."""
        bad = np.zeros(self.rows_read, dtype=bool)
        for a in self.arrays.values():
            bad |= ~np.isfinite(a).reshape(self.rows_read, -1).all(axis=1)
        return bad

    def same_rows(self, a_rows: np.ndarray, b_rows: np.ndarray) -> np.ndarray:
        """Whether rows ``a_rows[i]`` and ``b_rows[i]`` hold the same values, bool."""
        same = np.ones(a_rows.size, dtype=bool)
        for a in self.arrays.values():
            same &= (a[a_rows] == a[b_rows]).reshape(a_rows.size, -1).all(axis=1)
        return same

    def take(self, keep: np.ndarray) -> dict[str, np.ndarray]:
        """The kept rows' arrays (no copy when all are kept); the table lets go of them."""
        arrays = self.arrays if keep.all() else {k: a[keep] for k, a in self.arrays.items()}
        self.arrays = {}
        return arrays

    def lines(self, rows: Sequence[int]) -> dict[int, int]:
        """File line numbers of some 0-based data rows (for messages)."""
        out: dict[int, int] = {}
        starts = [s.row0 for s in self.spans]
        rest = []
        for r in (int(x) for x in rows):
            k = bisect.bisect_right(starts, r) - 1
            span = self.spans[k] if k >= 0 else None
            if span is not None and r < span.row0 + span.n_rows and span.n_rows == span.n_lines:
                out[r] = span.line0 + (r - span.row0)
            else:
                rest.append(r)
        if rest:
            out.update(_scan_lines(self.path, self.compressed, self.header_line, rest))
        return out


def signal_groups(layout: LogLayout) -> list[tuple[str, tuple[str, ...]]]:
    """The table's arrays and their columns, in the order of ``layout.wanted``."""
    c = layout.columns
    dq = c.dq if layout.has_rates else ()
    groups = [
        ("t", (TIME_COLUMN,)),
        ("q", c.q),
        ("dq", dq),
        ("tau", c.tau),
        ("flags", layout.flags),
    ]
    return [(g, names) for g, names in groups if names]


def _scan_lines(path: Path, compressed: bool, header_line: int, rows: list[int]) -> dict[int, int]:
    """File lines of data rows, found by reading the file again (blank and ``#`` lines)."""
    wanted = set(rows)
    out: dict[int, int] = {}
    row = -1
    for lineno, line in file_lines(path, compressed):
        if lineno <= header_line or _skipped(line):
            continue
        row += 1
        if row in wanted:
            out[row] = lineno
            if len(out) == len(wanted):
                break
    return out


def _skipped(line: str) -> bool:
    """Whether a line holds no data row (blank, or a comment)."""
    s = line.strip()
    return not s or s.startswith("#")


def read_table(
    path: Path, cols: LogColumns, velocity: str, rep: ReadReport, progress: bool = True
) -> LogTable:
    """The header checked and the used columns of every data row read as numbers (LogError
    for an unreadable file, a bad header or cell, or fewer than MIN_ROWS rows)."""
    with LogSource(path, progress=progress, header_hint=",".join(cols.columns())) as src:
        header_line, text = src.header()
        header = parse_header(text, path, cols)
        layout = check_header(header, path, cols, velocity)
        report_unknown_columns(header, cols, rep)
        parser = _BlockParser(path, layout, rep)
        groups = signal_groups(layout)
        rows = [_Rows(len(names)) for _, names in groups]
        spans: list[BlockSpan] = []
        n = 0
        for block in src.blocks():
            data = parser.parse(block, n)
            if n == 0:
                for r in rows:
                    r.capacity = _capacity(src.size, src.compressed, block, data.shape[0])
            spans.append(BlockSpan(n, data.shape[0], block.first_line, block.n_lines))
            at = 0
            for r, (_, names) in zip(rows, groups, strict=True):
                r.append(data[:, at : at + len(names)])
                at += len(names)
            n += data.shape[0]
        compressed = src.compressed
    arrays = {g: r.finish() for r, (g, _) in zip(rows, groups, strict=True)}
    arrays["t"] = arrays["t"].reshape(-1)
    table = LogTable(path, layout, arrays, header_line, compressed, spans, n)
    if table.rows_read < MIN_ROWS:
        msg = (
            f"has {table.rows_read} data row(s); a log needs at least {MIN_ROWS} (and, to "
            "identify anything, many windows Δt of motion)"
        )
        raise LogError(msg, path, row=table.rows_read)
    return table


def _capacity(size: int, compressed: bool, first: TextBlock, rows: int) -> int:
    """Rows to allocate after the first block (of a gzip file: the block's, then grown)."""
    if compressed or rows == 0:
        return rows
    return int(size * rows / max(1, len(first.text)) * CAPACITY_MARGIN) + 1


class _Rows:
    """A (rows, k) array filled block by block, grown in place (``ndarray.resize``)."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.a = np.empty((0, k))
        self.capacity = 0
        self.n = 0

    def append(self, block: np.ndarray) -> None:
        m = block.shape[0]
        if m == 0:
            return
        if self.n + m > self.a.shape[0]:
            grown = max(self.n + m, int(self.a.shape[0] * GROWTH), self.capacity)
            self.a.resize((grown, self.k), refcheck=False)
        self.a[self.n : self.n + m] = block
        self.n += m

    def finish(self) -> np.ndarray:
        self.a.resize((self.n, self.k), refcheck=False)
        return self.a


def _is_number(cell: str) -> bool:
    """Whether numpy reads the cell as a float (Python's ``float`` also takes ``1_000``)."""
    if not cell.isascii() or "_" in cell:
        return False
    try:
        float(cell)
    except ValueError:
        return False
    return True


class _BlockParser:
    """Parses blocks of lines into the used columns (see the module docstring)."""

    def __init__(self, path: Path, layout: LogLayout, rep: ReadReport) -> None:
        self.path = path
        self.layout = layout
        self.rep = rep
        self.n_fields = len(layout.header)
        self.used = [layout.header.index(c) for c in layout.wanted]
        self.only_used = False  # after text was found in an ignored column

    def parse(self, block: TextBlock, rows_before: int) -> np.ndarray:
        """The used columns of a block's data rows."""
        try:
            return self._fast(block.text)
        except ValueError:
            pass
        problem = self._locate(block, rows_before)
        if problem is not None:
            raise problem
        text = "".join(ln for ln in block.text.splitlines(keepends=True) if ln.strip())
        if not self.only_used:
            try:
                return self._fast(text)
            except ValueError:
                self.only_used = True
                self.rep.notes.append("text cells in ignored columns were skipped")
        try:
            return self._fast(text)
        except ValueError as exc:
            raise self._locate_by_line(block, rows_before, exc) from None

    def _fast(self, text: str) -> np.ndarray:
        """numpy's parse; ValueError for a bad cell or a row's field count."""
        usecols = self.used if self.only_used else None
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "loadtxt: input contained no data")
            data = np.loadtxt(
                io.StringIO(text),
                delimiter=",",
                comments="#",
                quotechar='"',
                ndmin=2,
                usecols=usecols,
                dtype=float,
            )
        if data.size == 0:
            return np.empty((0, len(self.used)))
        if usecols is not None:
            return data
        if data.shape[1] != self.n_fields:
            raise ValueError("field count")
        return data[:, self.used]

    def _rows(self, block: TextBlock, rows_before: int) -> Iterator[tuple[int, int, str]]:
        """(1-based data row, file line, text) of each data line of a block."""
        row = rows_before
        for k, line in enumerate(block.text.splitlines()):
            if _skipped(line):
                continue
            row += 1
            yield row, block.first_line + k, line.split("#", 1)[0]

    def _locate(self, block: TextBlock, rows_before: int) -> LogError | None:
        """The error of the first row with a wrong field count or a bad used cell, or None."""
        for row, lineno, line in self._rows(block, rows_before):
            fields = next(csv.reader([line]))
            if len(fields) != self.n_fields and (
                not self.only_used or len(fields) <= max(self.used)
            ):
                return self._field_count_error(row, lineno, line, len(fields))
            for name, j in zip(self.layout.wanted, self.used, strict=True):
                cell = fields[j].strip()
                if not _is_number(cell):
                    return self._cell_error(name, row, lineno, cell)
        return None

    def _field_count_error(self, row: int, lineno: int, line: str, n: int) -> LogError:
        hint = " (a decimal comma? use '.' as the decimal separator)" if n > self.n_fields else ""
        msg = (
            f"data row {row} (line {lineno}) has {n} fields, the header has "
            f"{self.n_fields}{hint}; fix or delete that row"
        )
        return LogError(msg, self.path, row=row, value=line.strip())

    def _cell_error(self, name: str, row: int, lineno: int, cell: str) -> LogError:
        what = "is empty" if cell == "" else f"is {cell!r}, not a number"
        unit = self.layout.columns.unit(name)
        must = "0 or 1" if unit == "0/1" else f"a number in {unit}"
        msg = (
            f"column {name!r}, data row {row} (line {lineno}) {what}; every cell of "
            f"{name!r} must be {must} (fill the cell or delete the row; missing samples are "
            "not guessed)"
        )
        return LogError(msg, self.path, column=name, row=row, value=cell)

    def _locate_by_line(self, block: TextBlock, rows_before: int, exc: ValueError) -> LogError:
        """The first line numpy cannot parse on its own."""
        usecols = self.used if self.only_used else None
        for row, lineno, line in self._rows(block, rows_before):
            try:
                np.loadtxt([line], delimiter=",", quotechar='"', usecols=usecols, ndmin=2)
            except ValueError as err:
                msg = (
                    f"data row {row} (line {lineno}) cannot be read as numbers ({err}); write "
                    "plain decimal numbers"
                )
                return LogError(msg, self.path, row=row, value=line.strip())
        return LogError(
            f"lines {block.first_line}–{block.first_line + block.n_lines - 1} cannot be read "
            f"as numbers ({exc})",
            self.path,
        )
