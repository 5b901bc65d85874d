"""Reading a TOML file for a front end: the parsed data and where each key was written.

The line index is built in one pass over the text (validation stays linear in the file size):
table headers, `key = value` lines (dotted and quoted keys), the keys of inline tables, and the
string items of arrays (connections, recorded variables), by position.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..model.spec import LineMap

MAX_FILE_BYTES = 16 * 2**20  # a scenario or sweep file larger than this is refused unread
_BARE = r"[A-Za-z0-9_-]+"
_QUOTED = r'"(?:[^"\\]|\\.)*"|\'[^\']*\''
_KEY = rf"(?:{_BARE}|{_QUOTED})(?:\s*\.\s*(?:{_BARE}|{_QUOTED}))*"
_HEADER = re.compile(rf"^\[\[?\s*({_KEY})\s*\]\]?")
_ASSIGNMENT = re.compile(rf"^({_KEY})\s*=(?!=)\s*(.*)$")
_INLINE_KEY = re.compile(rf"(?:\{{|,)\s*({_KEY})\s*=")
_PART = re.compile(rf"{_BARE}|{_QUOTED}")
_STRING = re.compile(_QUOTED)


def read_toml(path: Path, what: str) -> tuple[dict[str, Any], LineMap]:
    """(the parsed document, its LineMap); a ScenarioError names the file and why it is unreadable."""
    label = str(path)
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{label}: the {what} is larger than {MAX_FILE_BYTES >> 20} MiB")
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[: exc.start].count(b"\n") + 1
        raise ScenarioError(f"{label}:{line}: the {what} is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read the {what} ({exc.strerror or exc})") from None
    return parse_toml(text, label), LineMap(label, index_lines(text))


def parse_toml(text: str, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"at line (\d+)", str(exc))
        line = found.group(1) if found else len(text.splitlines()) if "end of document" in str(exc) else None
        raise ScenarioError(f"{label}{f':{line}' if line else ''}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: TOML nested too deeply to read") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ScenarioError(f"{label}: TOML value cannot be read: {exc}") from None


def split_key(text: str) -> tuple[str, ...]:
    return tuple(part[1:-1] if part[0] in "\"'" else part for part in _PART.findall(text))


def index_lines(text: str) -> dict[tuple, int]:
    """Key path -> first line where it is written."""
    lines: dict[tuple, int] = {}
    table: tuple[str, ...] = ()
    array: tuple[str, ...] | None = None  # the key of a multi-line array being read, and its item count
    items = depth = 0
    in_multiline_string = False
    for number, raw in enumerate(text.splitlines(), start=1):
        if raw.count('"""') % 2 or raw.count("'''") % 2:
            in_multiline_string = not in_multiline_string
            continue
        if in_multiline_string:
            continue
        code = _without_comment(raw).strip()
        if array is not None:
            items, depth = _array_items(code, array, items, depth, number, lines)
            array = array if depth > 0 else None
            continue
        if header := _HEADER.match(code):
            table = split_key(header.group(1))
            _claim(lines, table, 1, number)
        elif assignment := _ASSIGNMENT.match(code):
            key = table + split_key(assignment.group(1))
            _claim(lines, key, len(table) + 1, number)
            value = assignment.group(2)
            if value.startswith("{"):
                for inner in _INLINE_KEY.finditer(value):
                    _claim(lines, key + split_key(inner.group(1)), len(key) + 1, number)
            elif value.startswith("["):
                items, depth = _array_items(value, key, 0, 0, number, lines)
                array = key if depth > 0 else None
    return lines


def _claim(lines: dict, key: tuple, first: int, number: int) -> None:
    for end in range(first, len(key) + 1):
        lines.setdefault(key[:end], number)


def _array_items(code: str, key: tuple, items: int, depth: int, number: int, lines: dict) -> tuple[int, int]:
    """Record the string items of an array on this line; returns (items so far, bracket depth)."""
    for _ in _STRING.finditer(code):
        lines.setdefault((*key, items), number)
        items += 1
    outside = _STRING.sub("", code)
    return items, depth + outside.count("[") - outside.count("]")


def _without_comment(line: str) -> str:
    if "#" not in line:
        return line
    quote = None
    for i, char in enumerate(line):
        if quote:
            if char == quote and line[i - 1] != "\\":
                quote = None
        elif char in "\"'":
            quote = char
        elif char == "#":
            return line[:i]
    return line
