"""Safe YAML loading with source locations for every value.

Specs are parsed with PyYAML's safe scanner/parser/composer into a node tree, which is then converted
into plain Python data by this module (PyYAML's object constructor is never run). Every problem is
raised as a :class:`~manipipe.core.errors.SpecError` whose lines read ``FILE:LINE:COL: field: message``.

Decisions worth knowing:

* Only the standard tags ``!!str``, ``!!int``, ``!!float``, ``!!bool``, ``!!null``, ``!!seq`` and
  ``!!map`` are allowed. Timestamps (``2024-01-01``, implicit or ``!!timestamp``) are kept as the
  string that was written. ``!!binary``, ``!!set``, ``!!omap``, ``!!pairs``, ``!!python/...`` and every
  custom ``!tag`` are refused.
* Merge keys (``<<: *base`` or ``<<: [*a, *b]``) are supported: keys written in the mapping win over
  merged ones, and earlier merge sources win over later ones (the YAML 1.1 merge rules). A quoted
  ``'<<'`` is an ordinary key.
* Floats in exponent form without a dot or exponent sign (``3e-4``, ``1e5``) are floats (YAML 1.2);
  plain PyYAML would read them as strings. Everything else follows PyYAML's safe (YAML 1.1) rules,
  so ``yes``/``no``/``on``/``off`` are booleans. ``.nan`` and ``.inf`` are kept as floats.
* Mapping keys must be strings: ``1:``, ``true:``, ``null:`` or ``[a]:`` as a key is an error.
* A value reached through an alias (``*name``) is located at the alias; the values inside it are
  located where they are written (in the anchored node).
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, NoReturn

import yaml
from yaml.constructor import SafeConstructor
from yaml.error import Mark
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.reader import ReaderError

from .errors import SourceLocation, SpecError, SpecProblem

__all__ = [
    "MAX_DEPTH",
    "MAX_NODES",
    "MAX_SPEC_BYTES",
    "LoadedYaml",
    "YamlPath",
    "format_path",
    "load_yaml_file",
    "load_yaml_text",
    "parse_override",
    "set_by_path",
]

MAX_SPEC_BYTES = 1024 * 1024
"""Largest spec file accepted, in bytes."""

MAX_NODES = 100_000
"""Most values (scalars, lists and mappings, with aliases expanded) a spec may produce."""

MAX_DEPTH = 100
"""Deepest nesting of lists and mappings a spec may have (with aliases expanded)."""

YamlPath = tuple[str | int, ...]

_TAG_PREFIX = "tag:yaml.org,2002:"
_STR = _TAG_PREFIX + "str"
_INT = _TAG_PREFIX + "int"
_FLOAT = _TAG_PREFIX + "float"
_BOOL = _TAG_PREFIX + "bool"
_NULL = _TAG_PREFIX + "null"
_SEQ = _TAG_PREFIX + "seq"
_MAP = _TAG_PREFIX + "map"
_TIMESTAMP = _TAG_PREFIX + "timestamp"
_MERGE = _TAG_PREFIX + "merge"
_VALUE = _TAG_PREFIX + "value"

# Scalar tags whose value is kept as the written string ("=" resolves to !!value, a plain "<<" that is
# not a key resolves to !!merge).
_STRING_TAGS = frozenset({_STR, _TIMESTAMP, _VALUE, _MERGE})
_SCALAR_TAGS = _STRING_TAGS | {_INT, _FLOAT, _BOOL, _NULL}
_KIND_OF_TAG = {_INT: "an integer", _FLOAT: "a float", _BOOL: "a boolean", _NULL: "null"}
_NULL_FORMS = frozenset({"", "~", "null", "Null", "NULL"})

_NOT_ALLOWED = (
    "is not allowed (specs may only contain plain mappings, lists, strings, numbers, booleans and null)"
)
_OVERRIDE_FORM = "expected the form dotted.key=value"
_SEGMENT = re.compile(r"[A-Za-z0-9_-]+")
_KEY_SEGMENT = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)")
_LINE_BREAK = re.compile("\r\n|[\n\r\x85\u2028\u2029]")
_CONSTRUCTOR = SafeConstructor()

_Entry = tuple[str, Mark | None, Node]


def format_path(path: Sequence[str | int]) -> str:
    """Dotted form of a path with list indices in brackets, as used in the ``field`` of problems.

    Args:
        path: Keys and list indices from the root, e.g. ``("ablate", "axes", 2, "values", 1)``.

    Returns:
        ``"ablate.axes[2].values[1]"``; ``""`` for the root. :func:`split_path` reads it back (``-o``
        also takes the plain dotted form ``ablate.axes.2.values.1``).
    """
    text = ""
    for part in path:
        if isinstance(part, int) and not isinstance(part, bool):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


_PATH_PART = re.compile(r"([^.\[\]]*)((?:\[\d+\])*)")


def split_path(text: str) -> tuple[str | int, ...] | None:
    """The path that ``text`` names (``a.b[0].c`` or ``a.b.0.c``; all-digit segments are list indices).

    Returns:
        The keys and indices, or None when ``text`` is not such a path (an empty segment, a stray bracket).
    """
    path: list[str | int] = []
    for segment in text.split("."):
        match = _PATH_PART.fullmatch(segment)
        if match is None or not match.group(1):
            return None
        key, indices = match.group(1), match.group(2)
        path.append(int(key) if key.isdigit() else key)
        path.extend(int(index) for index in re.findall(r"\d+", indices))
    return tuple(path)


@dataclass(frozen=True)
class LoadedYaml:
    """A parsed YAML document with the source location of every value and mapping key.

    Attributes:
        data: Plain Python data (dict, list, str, int, float, bool or None).
        file: Name used in locations.
        value_locations: Where each value starts, keyed by its path from the root (``()`` is the root).
        key_locations: For mapping entries, where the key starts, keyed by the entry's path.
    """

    data: Any
    file: str
    value_locations: dict[YamlPath, SourceLocation]
    key_locations: dict[YamlPath, SourceLocation]

    def locate(self, path: Sequence[str | int], *, prefer_key: bool = False) -> SourceLocation:
        """Best known location for ``path``.

        Args:
            path: Path from the root.
            prefer_key: Return where the key is written, if ``path`` is a mapping entry (for
                "unknown key" errors).

        Returns:
            The exact location if known, else that of the longest known prefix (so a missing field
            points at its parent mapping), else line 1, column 1.
        """
        path = tuple(path)
        if prefer_key and path in self.key_locations:
            return self.key_locations[path]
        for size in range(len(path), -1, -1):
            location = self.value_locations.get(path[:size])
            if location is not None:
                return location
        return SourceLocation(self.file, 1, 1)


class _TooDeepError(Exception):
    """Raised by the composer when nesting exceeds :data:`MAX_DEPTH`."""

    def __init__(self, mark: Mark | None) -> None:
        super().__init__("too deep")
        self.mark = mark


class _AliasNode(Node):
    """An alias occurrence (``*name``): keeps the alias's own position next to its target."""

    def __init__(self, target: Node, anchor: str, start_mark: Mark | None, end_mark: Mark | None) -> None:
        super().__init__(target.tag, target.value, start_mark, end_mark)
        self.target = target
        self.anchor = anchor


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with a nesting limit and alias occurrences kept as :class:`_AliasNode`.

    Only the scanner, parser, composer and resolver are used; nothing is constructed.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self.saw_alias = False

    def compose_node(self, parent: Node | None, index: int) -> Node | None:
        """Compose one node, refusing nesting deeper than :data:`MAX_DEPTH`."""
        if self.check_event(yaml.AliasEvent):
            event = self.get_event()  # type: ignore[no-untyped-call]
            anchor = event.anchor
            if anchor not in self.anchors:
                raise yaml.composer.ComposerError(
                    None, None, f"found undefined alias {anchor!r}", event.start_mark
                )
            self.saw_alias = True
            return _AliasNode(self.anchors[anchor], anchor, event.start_mark, event.end_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooDeepError(self.peek_event().start_mark)  # type: ignore[no-untyped-call]
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.2 floats such as 3e-4 and 1e5, which YAML 1.1 (and so PyYAML) reads as strings.
_Loader.add_implicit_resolver(
    _FLOAT,
    re.compile(r"^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+|[-+]?\.[0-9_]+[eE][-+]?[0-9]+)$"),
    list("-+0123456789."),
)


def _show_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG_PREFIX) :] if tag.startswith(_TAG_PREFIX) else tag


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _line_col(text: str, index: int) -> tuple[int, int]:
    """1-based line and column of ``text[index]``, counting line breaks the way PyYAML does."""
    line, start = 1, 0
    for match in _LINE_BREAK.finditer(text, 0, index):
        line += 1
        start = match.end()
    return line, index - start + 1


def _one_line(text: str) -> str:
    return " ".join(text.split())


class _Converter:
    """Turns a composed node tree into plain data, recording locations and collecting problems."""

    def __init__(self, file: str, col_offset: int) -> None:
        self.file = file
        self.col_offset = col_offset
        self.problems: list[SpecProblem] = []
        self.values: dict[YamlPath, SourceLocation] = {}
        self.keys: dict[YamlPath, SourceLocation] = {}
        self.count = 0
        self.saw_alias = False
        self.active: set[int] = set()
        self.flattening: set[int] = set()
        self.flat: dict[int, list[_Entry]] = {}
        self.reported: set[int] = set()

    def loc(self, mark: Mark | None) -> SourceLocation:
        if mark is None:
            return SourceLocation(self.file, 1, 1 + self.col_offset)
        shift = self.col_offset if mark.line == 0 else 0
        return SourceLocation(self.file, mark.line + 1, mark.column + 1 + shift)

    def report(self, node: Node, path: YamlPath, message: str) -> None:
        if id(node) in self.reported:
            return
        self.reported.add(id(node))
        self.problems.append(SpecProblem(self.loc(node.start_mark), format_path(path), message))

    def fatal(self, mark: Mark | None, path: YamlPath, message: str) -> NoReturn:
        raise SpecError([*self.problems, SpecProblem(self.loc(mark), format_path(path), message)])

    def tick(self, mark: Mark | None, path: YamlPath) -> None:
        self.count += 1
        if self.count > MAX_NODES:
            message = f"the spec expands to more than {MAX_NODES} values"
            if self.saw_alias:
                message += (
                    "; aliases ('*name') that repeat anchors ('&name') which themselves contain aliases"
                    " multiply the size (an alias bomb)"
                )
            self.fatal(mark, path, message)

    # -- values -----------------------------------------------------------------------------------

    def convert(self, node: Node, path: YamlPath, depth: int) -> Any:
        self.values[path] = self.loc(node.start_mark)
        if isinstance(node, _AliasNode):
            if id(node.target) in self.active:
                self.fatal(
                    node.start_mark,
                    path,
                    f"recursive alias '*{node.anchor}': it refers to a list or mapping that contains it",
                )
            node = node.target
        return self.convert_target(node, path, depth)

    def convert_target(self, node: Node, path: YamlPath, depth: int) -> Any:
        self.tick(node.start_mark, path)
        if depth > MAX_DEPTH:
            self.fatal(node.start_mark, path, f"nesting is deeper than {MAX_DEPTH} levels")
        if id(node) in self.active:
            self.fatal(
                node.start_mark,
                path,
                "recursive structure: this mapping contains itself (through an alias or a merge key)",
            )
        if isinstance(node, ScalarNode):
            return self.scalar(node, path)
        if not self.check_tag(node, path):
            return None
        self.active.add(id(node))
        try:
            if isinstance(node, SequenceNode):
                return [self.convert(item, (*path, i), depth + 1) for i, item in enumerate(node.value)]
            assert isinstance(node, MappingNode)
            result: dict[str, Any] = {}
            for key, key_mark, value_node in self.flatten(node, path, 0):
                child = (*path, key)
                self.keys[child] = self.loc(key_mark)
                result[key] = self.convert(value_node, child, depth + 1)
            return result
        finally:
            self.active.discard(id(node))

    def check_tag(self, node: Node, path: YamlPath) -> bool:
        """Report a tag that is not allowed or does not fit the node kind; return whether it is fine."""
        kind, expected = {
            ScalarNode: ("a scalar", _SCALAR_TAGS),
            SequenceNode: ("a list", frozenset({_SEQ})),
            MappingNode: ("a mapping", frozenset({_MAP})),
        }[type(node)]
        if node.tag in expected:
            return True
        if node.tag in _SCALAR_TAGS | {_SEQ, _MAP}:
            self.report(node, path, f"YAML tag '{_show_tag(node.tag)}' cannot be used on {kind}")
        else:
            self.report(node, path, f"YAML tag '{_show_tag(node.tag)}' {_NOT_ALLOWED}")
        return False

    def scalar(self, node: ScalarNode, path: YamlPath) -> Any:
        if not self.check_tag(node, path):
            return None
        tag, text = node.tag, str(node.value)
        if tag in _STRING_TAGS:
            return text
        if tag == _NULL:
            if text in _NULL_FORMS:
                return None
            self.report(node, path, f"{_short(text)!r} is not a valid null (use null or ~)")
            return None
        try:
            if tag == _BOOL:
                return _CONSTRUCTOR.construct_yaml_bool(node)
            if tag == _INT:
                return _CONSTRUCTOR.construct_yaml_int(node)
            return _CONSTRUCTOR.construct_yaml_float(node)
        except (ValueError, KeyError, IndexError) as exc:
            detail = f" ({_one_line(str(exc))})" if isinstance(exc, ValueError) else ""
            self.report(node, path, f"{_short(text)!r} is not a valid {_show_tag(tag)} value{detail}")
            return None

    # -- mappings ---------------------------------------------------------------------------------

    def key_string(self, key_node: Node, path: YamlPath) -> str | None:
        target = key_node.target if isinstance(key_node, _AliasNode) else key_node
        if not isinstance(target, ScalarNode):
            what = "a list" if isinstance(target, SequenceNode) else "a mapping"
            self.report(key_node, path, f"mapping keys must be strings, not {what}")
            return None
        if target.tag in _STRING_TAGS:
            return str(target.value)
        text = str(target.value)
        if target.tag in _KIND_OF_TAG:
            if text == "":
                self.report(key_node, path, "mapping key is empty (read as null); keys must be strings")
            else:
                self.report(
                    key_node,
                    path,
                    f"mapping key {_short(text)} is read as {_KIND_OF_TAG[target.tag]}; keys must be"
                    f' strings (quote it: "{_short(text)}")',
                )
            return None
        self.check_tag(target, path)
        return None

    def flatten(self, node: MappingNode, path: YamlPath, merge_depth: int) -> list[_Entry]:
        """The entries of a mapping with merge keys applied (memoized per node)."""
        cached = self.flat.get(id(node))
        if cached is not None:
            return cached
        if id(node) in self.flattening:
            self.fatal(node.start_mark, path, "recursive merge: the mapping merges ('<<') itself")
        if merge_depth > MAX_DEPTH:
            self.fatal(node.start_mark, path, f"merge keys ('<<') are chained more than {MAX_DEPTH} deep")
        self.flattening.add(id(node))
        try:
            explicit: dict[str, _Entry] = {}
            merge_values: list[Node] = []
            merge_key: Node | None = None
            for key_node, value_node in node.value:
                if isinstance(key_node, ScalarNode) and key_node.tag == _MERGE:
                    if merge_key is not None:
                        self.report(key_node, (*path, "<<"), self.duplicate("<<", merge_key))
                    else:
                        merge_key = key_node
                        merge_values.append(value_node)
                    continue
                key = self.key_string(key_node, path)
                if key is None:
                    continue
                if key in explicit:
                    self.report(key_node, (*path, key), self.duplicate(key, explicit[key][1]))
                    continue
                explicit[key] = (key, key_node.start_mark, value_node)
            merged: dict[str, _Entry] = {}
            for merge_value in merge_values:
                for source in self.merge_sources(merge_value, path):
                    for entry in self.flatten(source, path, merge_depth + 1):
                        self.tick(entry[1], path)
                        if entry[0] not in explicit and entry[0] not in merged:
                            merged[entry[0]] = entry
            result = [*merged.values(), *explicit.values()]
        finally:
            self.flattening.discard(id(node))
        self.flat[id(node)] = result
        return result

    def duplicate(self, key: str, first: Node | Mark | None) -> str:
        mark = first.start_mark if isinstance(first, Node) else first
        where = f" (first defined on line {self.loc(mark).line})" if mark is not None else ""
        return f"duplicate key {_short(key)!r}{where}"

    def merge_sources(self, value: Node, path: YamlPath) -> list[MappingNode]:
        message = "merge key '<<' needs a mapping or a list of mappings (usually '*anchor' or [*a, *b])"
        target = value.target if isinstance(value, _AliasNode) else value
        if isinstance(target, MappingNode):
            return [target] if self.check_tag(target, path) else []
        if not isinstance(target, SequenceNode) or not self.check_tag(target, path):
            if isinstance(target, ScalarNode):
                self.report(value, (*path, "<<"), message)
            return []
        sources: list[MappingNode] = []
        for item in target.value:
            item_target = item.target if isinstance(item, _AliasNode) else item
            if isinstance(item_target, MappingNode):
                if self.check_tag(item_target, path):
                    sources.append(item_target)
            else:
                # Point at the alias when the list comes from an anchor written elsewhere.
                self.report(value if isinstance(value, _AliasNode) else item, (*path, "<<"), message)
        return sources


def _problem(file: str, line: int, column: int, message: str, field: str = "") -> SpecError:
    return SpecError([SpecProblem(SourceLocation(file, line, column), field, message)])


def _yaml_error(exc: yaml.MarkedYAMLError, conv: _Converter) -> SpecError:
    problem_mark, context_mark = exc.problem_mark, exc.context_mark
    if exc.context == "expected a single document in the stream":
        message = "the spec must be a single YAML document, but another document ('---') starts here"
    else:
        parts: list[str] = []
        if exc.context:
            context = exc.context
            if context_mark is not None and (
                problem_mark is None
                or (context_mark.line, context_mark.column) != (problem_mark.line, problem_mark.column)
            ):
                where = conv.loc(context_mark)
                context += f" at line {where.line}, column {where.column}"
            parts.append(context)
        if exc.problem:
            parts.append(exc.problem)
        if exc.note:
            parts.append(exc.note)
        message = "invalid YAML: " + _one_line(": ".join(parts) or str(exc))
    location = conv.loc(problem_mark or context_mark)
    return SpecError([SpecProblem(location, "", message)])


def _load_str(text: str, file: str, col_offset: int = 0) -> LoadedYaml | None:
    """Parse one YAML document; ``None`` when the text holds no document (only blanks/comments)."""
    conv = _Converter(file, col_offset)
    loader: _Loader | None = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
    except _TooDeepError as exc:
        location = conv.loc(exc.mark)
        raise SpecError([SpecProblem(location, "", f"nesting is deeper than {MAX_DEPTH} levels")]) from None
    except yaml.MarkedYAMLError as exc:
        raise _yaml_error(exc, conv) from None
    except ReaderError as exc:
        line, column = _line_col(text, int(exc.position))
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        column += col_offset if line == 1 else 0
        raise _problem(
            file, line, column, f"character {char!r} (U+{ord(char):04X}) is not allowed in a YAML spec"
        ) from None
    except yaml.YAMLError as exc:  # pragma: no cover - other PyYAML errors carry no position
        raise _problem(file, 1, 1 + col_offset, f"invalid YAML: {_one_line(str(exc))}") from None
    except RecursionError:  # pragma: no cover - the depth limit should stop this first
        raise _problem(file, 1, 1 + col_offset, f"nesting is deeper than {MAX_DEPTH} levels") from None
    finally:
        if loader is not None:
            loader.dispose()
    if node is None:
        return None
    conv.saw_alias = loader.saw_alias
    data = conv.convert(node, (), 1)
    if conv.problems:
        raise SpecError(conv.problems)
    return LoadedYaml(data=data, file=file, value_locations=conv.values, key_locations=conv.keys)


def _decode(raw: bytes, file: str) -> str:
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        prefix = raw[: exc.start].decode("utf-8", "replace")
        line, column = _line_col(prefix, len(prefix))
        message = f"the spec is not valid UTF-8: byte 0x{raw[exc.start]:02x} cannot be decoded ({exc.reason})"
        if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
            message += "; it looks like UTF-16, save it as UTF-8"
        raise _problem(file, line, column, message) from None


def load_yaml_text(text_or_bytes: str | bytes, *, file: str = "<string>") -> LoadedYaml:
    """Parse a spec given as text or as (UTF-8) bytes.

    Args:
        text_or_bytes: The YAML source. A leading byte-order mark is ignored.
        file: Name used in locations and messages.

    Returns:
        The data with the location of every value and key.

    Raises:
        SpecError: For any problem (encoding, size, syntax, duplicate keys, tags, keys that are not
            strings, alias bombs, recursion, nesting deeper than :data:`MAX_DEPTH`, an empty spec).
    """
    if isinstance(text_or_bytes, str):
        size = len(text_or_bytes)
        if size <= MAX_SPEC_BYTES:
            size = len(text_or_bytes.encode("utf-8", "surrogatepass"))
        text = text_or_bytes.removeprefix("\ufeff")
    else:
        size = len(text_or_bytes)
        text = ""
    if size > MAX_SPEC_BYTES:
        raise _problem(file, 1, 1, f"the spec is larger than the limit of {MAX_SPEC_BYTES} bytes (1 MiB)")
    if not isinstance(text_or_bytes, str):
        text = _decode(bytes(text_or_bytes), file)
    loaded = _load_str(text, file)
    if loaded is None or loaded.data is None:
        raise _problem(file, 1, 1, "the spec is empty")
    return loaded


def load_yaml_file(path: str | os.PathLike[str]) -> LoadedYaml:
    """Read and parse a spec file.

    Args:
        path: The file; its name (as given) is used in locations.

    Returns:
        The data with the location of every value and key.

    Raises:
        SpecError: ``FILE:1:1: cannot read spec: <reason>`` if the file cannot be read, or any problem
            :func:`load_yaml_text` reports.
    """
    file = os.fspath(path)
    try:
        kind = _not_a_regular_file(os.stat(file).st_mode)  # noqa: PTH116 - no open() before this
        if kind is None:
            # O_NONBLOCK: a FIFO put in its place since the stat opens at once instead of waiting for a writer
            descriptor = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
            with os.fdopen(descriptor, "rb") as handle:
                kind = _not_a_regular_file(os.fstat(handle.fileno()).st_mode)
                raw = handle.read(MAX_SPEC_BYTES + 1) if kind is None else b""
    except OSError as exc:
        raise _problem(file, 1, 1, f"cannot read spec: {exc.strerror or exc}") from None
    if kind is not None:
        raise _problem(file, 1, 1, f"cannot read spec: it is {kind}, not a regular file")
    return load_yaml_text(raw, file=file)


def _not_a_regular_file(mode: int) -> str | None:
    """What a file of ``mode`` is when it is no regular file ("a directory", "a FIFO", ...); None for a regular one."""
    if stat.S_ISREG(mode):
        return None
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def parse_override(text: str, *, index: int) -> tuple[tuple[str | int, ...], Any, SourceLocation]:
    """Parse a command-line override such as ``policy.params.lr=3e-4`` or ``train.transitions=[1, 2]``.

    The text is split on the first ``=``. The key is a dotted path whose segments contain letters,
    digits, ``_`` and ``-``; all-digit segments are list indices and come back as ``int``. Spaces
    around the key are ignored. The value is one YAML value read with the same rules as a spec (an
    empty value is an error: write ``null`` or ``''``).

    Args:
        text: The override as typed.
        index: Its 1-based position among the overrides, used in the location name
            ``<override -o #INDEX>``.

    Returns:
        ``(path, value, location)``, where ``location`` points at the start of the value.

    Raises:
        SpecError: With one line naming the override and the form ``dotted.key=value``.
    """
    file = f"<override -o #{index}>"

    def fail(column: int, field: str, message: str) -> NoReturn:
        raise _problem(file, 1, column, f"override {text!r}: {message}; {_OVERRIDE_FORM}", field)

    equals = text.find("=")
    if equals < 0:
        fail(1, "", "no '=' found")
    key_text = text[:equals]
    if not key_text.strip():
        fail(1, "", "the key before '=' is empty")
    column = len(key_text) - len(key_text.lstrip()) + 1
    path: list[str | int] = []
    for segment in key_text.strip().split("."):
        match = _KEY_SEGMENT.fullmatch(segment)
        if match is None:
            if segment:
                message = (f"key segment {segment!r} may only contain letters, digits, '_' and '-' "
                           "(and list indices in brackets, e.g. axes[0])")
            else:
                message = "the key has an empty segment"
            fail(column, format_path(path), message)
        name = match.group(1)
        path.append(int(name) if name.isdigit() else name)
        path.extend(int(index) for index in re.findall(r"\d+", match.group(2)))
        column += len(segment) + 1
    field = format_path(path)
    value_text = text[equals + 1 :]
    value_column = equals + 2
    if not value_text.strip():
        fail(
            value_column,
            field,
            "the value after '=' is empty (write null or '' to set null or an empty string)",
        )
    try:
        loaded = _load_str(value_text, file, col_offset=equals + 1)
    except SpecError as exc:
        raise SpecError(
            [
                replace(
                    problem,
                    field=(f"{field}.{problem.field}" if field and problem.field and not problem.field.startswith("[")
                           else field + problem.field),
                    message=f"override {text!r} has an invalid value: {problem.message}; {_OVERRIDE_FORM}",
                )
                for problem in exc.problems
            ]
        ) from None
    if loaded is None:
        hint = ""
        if value_text.lstrip().startswith("#"):
            hint = f" ('#' starts a YAML comment; quote the value: {key_text.strip()}='{value_text.strip()}')"
        fail(value_column, field, f"the value after '=' is empty{hint}")
    return tuple(path), loaded.data, loaded.value_locations[()]


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value})"
    if isinstance(value, str):
        return f"a string ({_short(value, 30)!r})"
    return f"a {type(value).__name__}"


def set_by_path(data: dict[str, Any], path: Sequence[str | int], value: Any) -> str | None:
    """Set ``value`` at ``path`` in ``data`` (used to apply overrides), creating missing mappings.

    Missing keys, and keys whose value is null, become empty mappings on the way down. Integer
    segments index lists (the index must exist); on a mapping they are used as string keys.

    Args:
        data: The spec data, changed in place.
        path: Keys and list indices from the root.
        value: The value to store.

    Returns:
        ``None`` on success, else a one-line message saying why the path cannot be set (it crosses
        a value that is neither a mapping nor a list, uses a key on a list, or an index out of range);
        ``data`` is then left unchanged.
    """
    if not path:
        return "the key is empty"
    target = format_path(path)
    # Check the whole path first so that a failure leaves ``data`` unchanged.
    node: Any = data
    for depth, segment in enumerate(path):
        here = format_path(path[:depth]) or "the spec root"
        if isinstance(node, dict):
            node = node.get(str(segment))
        elif isinstance(node, list):
            if not isinstance(segment, int) or isinstance(segment, bool):
                return f"cannot set {target}: {here} is a list, so {segment!r} must be an index instead"
            if not 0 <= segment < len(node):
                return (
                    f"cannot set {target}: index {segment} is out of range for {here} (a list of {len(node)})"
                )
            node = node[segment]
        else:
            return f"cannot set {target}: {here} is {_describe(node)}, not a mapping or a list"
        if node is None:
            break
    container: Any = data
    for depth, segment in enumerate(path):
        key = str(segment) if isinstance(container, dict) else segment
        if depth == len(path) - 1:
            container[key] = value
        else:
            if (container.get(key) if isinstance(container, dict) else container[key]) is None:
                container[key] = {}
            container = container[key]
    return None
