"""The input file of a log, only ever opened for reading: checked before it is parsed,
decompressed if it is gzip (recognised by its first two bytes, :data:`GZIP_MAGIC`, whatever
its name), read as UTF-8 text in blocks of whole lines, with a progress bar (bytes, with the
file's size as total) for large files.

A folder, FIFO, socket or device is refused before it is opened (opening a FIFO would block,
a device never ends); a binary file (NUL bytes in its first :data:`BINARY_SNIFF_BYTES`, or an
archive other than gzip) before it is parsed.
"""

from __future__ import annotations

import gzip
import sys
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from io import BufferedIOBase
from pathlib import Path
from typing import Any

from ..exceptions import LogError, input_file_problem

BINARY_SNIFF_BYTES = 65536
"""Bytes read (after decompression) to tell a binary file from text."""
BLOCK_BYTES = 1 << 22
"""Bytes of text parsed at a time (4 MiB, about 35 000 rows of a 3-joint log: the text's
copies while a block is parsed stay small next to the table)."""
MAX_LINE_BYTES = 1 << 20
"""A longer line (1 MiB: 40 000 columns of 25 characters) is refused, not held in memory."""
PROGRESS_MIN_BYTES = 20 * 2**20
"""Files larger than this (20 MiB, on disk) are read with a progress bar on stderr."""
GZIP_MAGIC = b"\x1f\x8b"
"""The first two bytes of a gzip file."""
BOM = b"\xef\xbb\xbf"
_ARCHIVES = (
    (b"PK\x03\x04", "a zip archive: extract the CSV from it"),
    (b"\xfd7zXZ\x00", "an xz file: decompress it (xz -d)"),
    (b"BZh", "a bzip2 file: decompress it (bunzip2)"),
    (b"\x28\xb5\x2f\xfd", "a zstd file: decompress it (zstd -d)"),
    (b"7z\xbc\xaf\x27\x1c", "a 7-zip archive: extract the CSV from it"),
)
_GZIP_ERRORS = (gzip.BadGzipFile, EOFError, zlib.error)


@dataclass(frozen=True)
class TextBlock:
    """``n_lines`` whole lines of the file's text (each ending in a newline, but the file's
    last), the first at 1-based file line ``first_line``."""

    text: str
    first_line: int
    n_lines: int


class LogSource:
    """A log file opened for reading (a context manager): the header line, then the rest in
    :class:`TextBlock` s; LogError for a path that is not a regular file, a binary file, a
    corrupt gzip file, or text that is not UTF-8."""

    def __init__(self, path: Path, *, progress: bool = True, header_hint: str = "") -> None:
        self.path = path
        self.header_hint = header_hint
        problem = input_file_problem(path)
        if problem is not None:
            raise LogError(f"{problem}; give the path of a CSV log (see docs/hardware.md)", path)
        self.size = path.stat().st_size
        self.compressed = self._sniff()
        self._raw: BufferedIOBase = self._open_raw()
        self._stream = gzip.GzipFile(fileobj=self._raw) if self.compressed else self._raw
        self._line = 0
        self._bar: Any = _progress_bar(path, self.size) if progress else None
        self._shown = 0

    def __enter__(self) -> LogSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._stream.close()
        self._raw.close()

    def _open_raw(self) -> BufferedIOBase:
        try:
            return open(self.path, "rb")
        except OSError as exc:
            raise LogError(f"cannot be opened ({exc.strerror or exc})", self.path) from exc

    def _sniff(self) -> bool:
        """Whether the file is gzip; refuse a binary file (NUL bytes, another archive)."""
        with self._open_raw() as raw:
            head = self._read(raw, BINARY_SNIFF_BYTES)
            compressed = head[:2] == GZIP_MAGIC
            if compressed:
                raw.seek(0)
                with gzip.GzipFile(fileobj=raw) as gz:
                    head = self._read(gz, BINARY_SNIFF_BYTES)
        what = next((w for magic, w in _ARCHIVES if head.startswith(magic)), None)
        if what is not None or b"\x00" in head:
            raise LogError(
                f"is a binary file ({what or 'it holds NUL bytes'}), not a CSV log; export the "
                "log as UTF-8 CSV text (plain or gzip-compressed) with the header "
                f"{self.header_hint}",
                self.path,
            )
        return compressed

    def _read(self, stream: BufferedIOBase, n: int = -1, line: bool = False) -> bytes:
        try:
            return stream.readline(MAX_LINE_BYTES + 1) if line else stream.read(n)
        except _GZIP_ERRORS as exc:
            raise LogError(
                f"is a gzip file that cannot be decompressed ({exc}): truncated or corrupt; "
                "compress the CSV again, or give it uncompressed",
                self.path,
            ) from exc
        except OSError as exc:
            raise LogError(f"cannot be read ({exc.strerror or exc})", self.path) from exc

    def header(self) -> tuple[int, str]:
        """The header's 1-based line number and text (blank and ``#`` lines skipped)."""
        while True:
            raw = self._read(self._stream, line=True)
            if not raw:
                raise LogError(
                    f"is empty: no header line; the first line must be {self.header_hint}",
                    self.path,
                )
            if self._line == 0 and raw.startswith(BOM):
                raw = raw[len(BOM) :]
            self._line += 1
            self._check_length(raw, self._line)
            text = self._decode(raw, self._line)
            if text.strip() and not text.strip().startswith("#"):
                return self._line, text

    def blocks(self) -> Iterator[TextBlock]:
        """The lines after the header, :data:`BLOCK_BYTES` at a time (whole lines)."""
        tail = b""
        while True:
            chunk = self._read(self._stream, BLOCK_BYTES)
            self._advance()
            if not chunk:
                if tail:
                    yield self._block(tail)
                return
            cut = chunk.rfind(b"\n") + 1
            if cut == 0:  # a line longer than a block
                tail += chunk
                self._check_length(tail, self._line + 1)
                continue
            yield self._block(b"".join((tail, memoryview(chunk)[:cut])))
            tail = chunk[cut:]

    def _check_length(self, line: bytes, lineno: int) -> None:
        if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
            msg = f"line {lineno} is longer than {MAX_LINE_BYTES} bytes: not a CSV log"
            raise LogError(msg + "; give a CSV file with one row per line", self.path)

    def _block(self, data: bytes) -> TextBlock:
        n = data.count(b"\n") + (0 if data.endswith(b"\n") else 1)
        block = TextBlock(self._decode(data, self._line + 1), self._line + 1, n)
        self._line += n
        return block

    def _decode(self, data: bytes, first_line: int) -> str:
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = first_line + data[: exc.start].count(b"\n")
            raise LogError(
                f"is not UTF-8 text (line {line}: {exc}); save the log as a UTF-8 CSV file",
                self.path,
            ) from exc

    def _advance(self) -> None:
        if self._bar is None:
            return
        pos = self._raw.tell()
        self._bar.update(pos - self._shown)
        self._shown = pos


def file_lines(path: Path, compressed: bool) -> Iterator[tuple[int, str]]:
    """Every line of a log from the start, with its 1-based number (a second pass over the
    file, for the messages that name lines; the file was checked by :class:`LogSource`)."""
    with open(path, "rb") as raw:
        stream: BufferedIOBase = gzip.GzipFile(fileobj=raw) if compressed else raw
        with stream:
            for lineno, line in enumerate(stream, start=1):
                text = line.decode("utf-8", errors="replace")
                yield lineno, text.removeprefix("\ufeff") if lineno == 1 else text


def _progress_bar(path: Path, size: int) -> Any:
    """A tqdm bar over the file's bytes on stderr, or ``None`` for a small file."""
    if size <= PROGRESS_MIN_BYTES:
        return None
    from tqdm import tqdm

    return tqdm(total=size, unit="B", unit_scale=True, unit_divisor=1024, leave=False,
                desc=f"reading {path.name}", file=sys.stderr, dynamic_ncols=True)  # fmt: skip
