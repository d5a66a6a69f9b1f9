"""Delimited text logs (CSV, TSV, ...): the layout is found here, the cells are parsed by pyarrow.

* encoding: UTF-8 (with or without BOM), UTF-16 with BOM (spreadsheet "Unicode text"), else
  Latin-1 (a header with ``°`` or ``µ`` written by an older tool);
* comment lines (``#``, ``%``, ``//``) and blank lines anywhere are skipped; a first line
  ``sep=;`` (spreadsheet export) names the delimiter;
* the delimiter is the one of tab, ``;``, ``,``, ``|`` that splits the header and the first
  rows into the same number (> 1) of fields, else runs of white space;
* the first line is the header (column names); if it holds only numbers there is no header and
  the columns are named ``1``, ``2``, ...; a next line with no number in it is a units row;
* decimal commas are accepted with a ``;`` or tab delimiter.

Rows are reported by their line number in the file.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from .source import Column, LogError, Source

COMMENTS = ("#", "%", "//")
DELIMITERS = ("\t", ";", ",", "|")
WHITESPACE = " "
SNIFF_ROWS = 50
_DECIMAL_COMMA = re.compile(r"^[+-]?\d+,\d+([eE][+-]?\d+)?$")


def decode_text(raw: bytes) -> str:
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise LogError(f"not readable UTF-16 text (byte {exc.start})") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def looks_like_text(head: bytes) -> bool:
    """True if the first bytes of a file can be a text log."""
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        return True
    if b"\x00" in head:
        return False
    controls = sum(1 for b in head if b < 32 and b not in (9, 10, 13))
    return controls <= len(head) // 100


def _is_number(cell: str) -> bool:
    try:
        float(cell.replace(",", ".", 1) if _DECIMAL_COMMA.match(cell) else cell)
    except ValueError:
        return False
    return True


def _split(line: str, delimiter: str) -> list[str]:
    if delimiter == WHITESPACE:
        return line.split()
    try:
        return next(csv.reader([line], delimiter=delimiter), [])
    except csv.Error as exc:   # e.g. a field of more than 128 kB: no cell of a log
        raise LogError(f"not readable as delimited text ({exc})") from None


def _sniff(lines: list[str]) -> str:
    best, best_n = None, 1
    for d in DELIMITERS:
        counts = {len(_split(line, d)) for line in lines}
        if len(counts) == 1 and (n := counts.pop()) > best_n:
            best, best_n = d, n
    if best is not None:
        return best
    counts = {len(line.split()) for line in lines}
    if len(counts) == 1 and counts.pop() > 1:
        return WHITESPACE
    # ragged: the delimiter that splits the header most; the parser then names the bad line
    return max(DELIMITERS, key=lambda d: len(_split(lines[0], d)))


def _layout(lines: list[str], delimiter: str | None):
    """Delimiter, column names, stated units, and how many of ``lines`` (the first non-comment
    lines of the file) are the header and units row (0, 1 or 2)."""
    if delimiter is None:
        delimiter = _sniff(lines[: SNIFF_ROWS + 1])
    header = [c.strip() for c in _split(lines[0], delimiter)]
    if all(_is_number(c) for c in header if c) and any(header):
        return delimiter, [str(k + 1) for k in range(len(header))], [None] * len(header), 0
    names = [h if h else str(k + 1) for k, h in enumerate(header)]
    units: list[str | None] = [None] * len(header)
    skip = 1
    if len(lines) > 1:
        cells = [c.strip() for c in _split(lines[1], delimiter)]
        if any(cells) and not any(_is_number(c) for c in cells if c):
            for k, c in enumerate(cells[: len(names)]):
                units[k] = c or None
            skip = 2
    return delimiter, names, units, skip


def _decimal(lines: list[str], delimiter: str) -> str:
    if delimiter in ("\t", ";", WHITESPACE):
        probe = [c.strip() for line in lines[:SNIFF_ROWS] for c in _split(line, delimiter)]
        if any(_DECIMAL_COMMA.match(c) for c in probe):
            return ","
    return "."


def _is_comment(line: str) -> bool:
    return not line.strip() or line.lstrip().startswith(COMMENTS)


def read(path: Path) -> Source:
    try:
        raw, padding = _unpadded(path)
    except OSError as exc:
        raise LogError(f"cannot read ({exc.strerror or type(exc).__name__})") from None
    text = decode_text(raw)
    del raw
    src = _read_fast(text) or _read_lines(text)
    if padding:
        src.messages.append(f"{padding / 1e6:.3g} MB of NUL bytes after the text (a "
                            "preallocated logger file's padding) left out")
    return src


_SCAN_CHUNK = 1 << 24   # bytes: the NUL scan holds one chunk at a time


def _unpadded(path: Path) -> tuple[bytes, int]:
    """The file's bytes without the NUL bytes a logger pads a preallocated file with, and how
    many were left out. A NUL byte with text after it is no padding: LogError naming its line
    (found before the file is read whole, so a damaged file costs one chunk of memory).
    UTF-16 text (with its byte-order mark) is read as it is."""
    with open(path, "rb") as f:
        if f.read(2) in (b"\xff\xfe", b"\xfe\xff"):
            return path.read_bytes(), 0
        f.seek(0)
        first = None      # offset of the first NUL byte
        lines = 1         # the line it is on
        offset = 0
        while chunk := f.read(_SCAN_CHUNK):
            if first is None:
                k = chunk.find(b"\x00")
                if k >= 0:
                    first = offset + k
                    lines += chunk.count(b"\n", 0, k)
                    chunk = chunk[k:]
                    offset += k
                else:
                    lines += chunk.count(b"\n")
            if first is not None and chunk.strip(b"\x00\r\n\t "):
                at = offset + len(chunk) - len(chunk.lstrip(b"\x00"))
                raise LogError(f"line {lines} holds a NUL byte (at byte {first}) and text follows "
                               f"at byte {at}: not a text log (damaged, or a binary file)")
            offset += len(chunk)
        f.seek(0)
        if first is None:
            return f.read(), 0
        return f.read(first), offset - first


_HEAD_CHARS = 1 << 16
_LINE_STARTS_TO_CHECK = np.frombuffer(b"#%/\n\r \t", np.uint8)
_SKIPPED = re.compile(r"^[ \t]*(?:#|%|//|\r?$)", re.M)


def _read_fast(text: str) -> Source | None:
    """The common case in one pass of pyarrow: comments (if any) only above the header, no
    blank or comment line among the data. None when that is not so (or the data is bad)."""
    head = text[:_HEAD_CHARS].splitlines(keepends=True)
    if len(text) > _HEAD_CHARS:
        head = head[:-1]
    h = next((i for i, line in enumerate(head) if not _is_comment(line)), None)
    if h is None or re.match(r"^\s*sep=", head[h]):
        return None
    lines = [line.rstrip("\r\n") for line in head[h: h + SNIFF_ROWS + 2]]
    if any(_is_comment(line) for line in lines):
        return None
    delimiter, names, units, skip = _layout(lines, None)
    if delimiter == WHITESPACE or skip >= len(lines):
        return None
    offset = sum(len(line) for line in head[: h + skip])
    payload = text[offset:].rstrip("\r\n").encode("utf-8")
    b = np.frombuffer(payload, np.uint8)
    starts = b[np.flatnonzero(b[:-1] == 10) + 1] if b.size > 1 else b[:0]
    if np.isin(starts, _LINE_STARTS_TO_CHECK).any() and _SKIPPED.search(payload.decode("utf-8")):
        return None
    table = _arrow_csv(payload, delimiter, len(names), _decimal(lines[skip:], delimiter))
    if table is None:
        return None
    first = h + skip + 1
    cols = [Column(name, table[k], units[k]) for k, name in enumerate(names)]
    return Source("CSV" if delimiter == "," else "delimited text", cols,
                  row=lambda i: f"line {first + i}")


def _read_lines(text: str) -> Source:
    numbered = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    delimiter = None
    if numbered and (m := re.match(r"^\s*sep=(.)\s*$", numbered[0][1])):
        delimiter = m.group(1)
        numbered = numbered[1:]
    body = [(n, line) for n, line in numbered if not _is_comment(line)]
    if not body:
        raise LogError("no header and no data rows (the file is empty or only comments)")
    delimiter, names, units, skip = _layout([line for _, line in body[: SNIFF_ROWS + 2]], delimiter)
    data = body[skip:]
    if not data:
        raise LogError("has a header but no data rows")
    lines = np.array([n for n, _ in data])
    table = _parse(data, delimiter, len(names), _decimal([line for _, line in data], delimiter))
    cols = [Column(name, table[k], units[k]) for k, name in enumerate(names)]
    return Source("CSV" if delimiter == "," else "delimited text", cols,
                  row=lambda i: f"line {int(lines[min(i, lines.size - 1)])}")


def _arrow_csv(payload: bytes, delimiter: str, width: int, decimal: str) -> list | None:
    """The columns parsed by pyarrow (numbers, date-times, text); None if it cannot parse."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    names = [f"c{k}" for k in range(width)]
    try:
        table = pcsv.read_csv(
            io.BytesIO(payload),
            read_options=pcsv.ReadOptions(column_names=names, block_size=1 << 24),
            parse_options=pcsv.ParseOptions(delimiter=delimiter),
            convert_options=pcsv.ConvertOptions(decimal_point=decimal))
    except pa.ArrowInvalid:
        return None
    return [_numpy(table.column(k)) for k in range(width)]


def _parse(data: list[tuple[int, str]], delimiter: str, width: int, decimal: str) -> list:
    if delimiter == WHITESPACE:
        payload = "\n".join("\t".join(line.split()) for _, line in data)
    else:
        payload = "\n".join(line for _, line in data)
    table = _arrow_csv(payload.encode("utf-8"), "\t" if delimiter == WHITESPACE else delimiter,
                       width, decimal)
    if table is not None:
        return table
    for n, line in data:
        try:
            got = len(_split(line, delimiter))
        except LogError as exc:
            raise LogError(f"line {n}: {exc}") from None
        if got != width:
            raise LogError(f"line {n} has {got} fields, the header has {width}")
    raise LogError("not readable as delimited text (a quote not closed?)")


def _numpy(col) -> np.ndarray:
    import pyarrow as pa

    if pa.types.is_null(col.type):
        return np.full(len(col), np.nan)
    return np.asarray(col.to_numpy())
