"""Reading the text files users hand us (inventories, structure files), bounded, with named errors.

Input size is bounded before anything is parsed, so no file can hold the planner for long or
grow its memory: the file must be a regular file of at most ``max_bytes`` (read with one bounded
``read``, so a 60 MB file or /dev/zero costs nothing); YAML is composed by a loader that refuses
nesting deeper than :data:`MAX_NESTING_DEPTH`, more than :data:`MAX_YAML_ALIASES` aliases,
integers of more than :data:`MAX_INTEGER_DIGITS` digits and documents whose alias-expanded size
exceeds :data:`MAX_DOCUMENT_NODES` nodes (a "billion laughs" file of 1 kB is refused, never
expanded); JSON nesting is measured before ``json.loads``, whose integers are bounded alike.
Measured on the shared 2-core machine: PyYAML's pure-Python loader needs ~30 s per MB, hence
libyaml's event parser under a Python composer (~5 s per MB), and the small byte limits below.
"""

from __future__ import annotations

from collections.abc import Callable
import json
import os
from pathlib import Path
import stat
from typing import Any

import numpy as np
import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import CollectionNode, MappingNode, Node, ScalarNode, SequenceNode
from yaml.resolver import Resolver

from .errors import ModquadError
from .limits import quote

try:  # libyaml's C scanner/parser: the fast path (PyYAML wheels ship it)
    from yaml._yaml import CParser as _EventParser
except ImportError:  # pragma: no cover - a PyYAML built without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _EventParser(Reader, Scanner, Parser):  # type: ignore[no-redef]
        """The pure-Python reader + scanner + parser (events only)."""

        def __init__(self, stream: str | bytes) -> None:
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            Parser.__init__(self)


#: Largest inventory file, bytes: ~3,000 modules in flow style (a 100-module file is ~9 kB).
MAX_INVENTORY_FILE_BYTES = 256 * 1024
#: Largest structure file, bytes: a saved plan of 100 modules with a few hundred generations of
#: layout history (``modquad-plan --output``) is well below this.
MAX_STRUCTURE_FILE_BYTES = 4 * 1024 * 1024
#: Deepest nesting of lists / mappings in a YAML or JSON file (the schemas need 4).
MAX_NESTING_DEPTH = 16
#: Most aliases (``*name``) in one YAML document.
MAX_YAML_ALIASES = 1000
#: Most nodes (scalars, lists, mappings) of a YAML document with every alias expanded.
MAX_DOCUMENT_NODES = 2_000_000
#: Most digits of an integer in a YAML or JSON file (any int64 has 19; Python refuses to parse
#: more than 4300 and would name ``sys.set_int_max_str_digits`` in its error).
MAX_INTEGER_DIGITS = 40
_INT_TAG = "tag:yaml.org,2002:int"


def allowed_directories(entries: list[str], share_dir: Path) -> list[Path]:
    """Directories of a ``structure_dirs``-style list: ``package://<name>`` (``<name>`` = the
    last part of ``share_dir``, e.g. ``package://modquad_opt``) is that share directory; any other
    entry is a path (relative ones from the working directory, e.g. ``.``).
    """
    directories = []
    for entry in entries:
        if entry.startswith(PACKAGE_PREFIX):
            name, _, rest = entry[len(PACKAGE_PREFIX) :].partition("/")
            if name != share_dir.name:
                raise ModquadError(
                    f"only {PACKAGE_PREFIX}{share_dir.name} is known, got {quote(entry)}"
                )
            directories.append(share_dir / rest if rest else share_dir)
        elif entry:
            directories.append(Path(entry).expanduser())
    return directories


def display_path(path: os.PathLike | str) -> str:
    """A path for an error message, cut to a bounded length."""
    text = str(path)
    return text if len(text) <= 200 else text[:100] + "..." + text[-60:]


def open_regular_file(path: Path, error: type[ModquadError]) -> int:
    """A read-only descriptor of the regular file ``path``, opened without blocking (a FIFO or
    a device cannot stall the caller) and checked with fstat; raises ``error`` with the reason.
    The caller closes it.
    """
    shown = display_path(path)
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as failure:
        raise error(f"cannot read {shown}: {failure.strerror or failure}") from None
    try:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise error(f"{shown} is not a regular file (a FIFO, device or directory)")
    except BaseException:
        os.close(descriptor)
        raise
    return descriptor


def read_text(path: Path, error: type[ModquadError], max_bytes: int) -> str:
    """The UTF-8 text of the regular file ``path`` of at most ``max_bytes`` bytes.

    Raises ``error`` with the reason for an unreadable, non-regular (FIFO, device, directory),
    too large or non-UTF-8 file. Opens without blocking (:func:`open_regular_file`) and reads
    at most ``max_bytes + 1`` bytes.
    """
    shown = display_path(path)
    descriptor = open_regular_file(path, error)
    try:
        with os.fdopen(descriptor, "rb", closefd=False) as stream:
            data = stream.read(max_bytes + 1)
    except OSError as failure:
        raise error(f"cannot read {shown}: {failure.strerror or failure}") from None
    finally:
        os.close(descriptor)
    if len(data) > max_bytes:
        raise error(f"{shown} is larger than the limit of {max_bytes} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{shown} is not a UTF-8 text file") from None


class _BoundedComposer(Composer):
    """PyYAML's composer with bounds on nesting depth and alias count, and (after composing) on
    the alias-expanded size of the document.
    """

    #: Provided by the event parser this composer is mixed with (see BoundedSafeLoader).
    check_event: Callable[..., bool]

    def __init__(self) -> None:
        super().__init__()
        self._depth = 0
        self._aliases = 0

    # ``index`` is the position in a sequence or the key node in a mapping
    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _LimitExceeded(f"more than {MAX_YAML_ALIASES} YAML aliases")
        self._depth += 1
        if self._depth > MAX_NESTING_DEPTH:
            raise _LimitExceeded(f"nested deeper than {MAX_NESTING_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_document(self) -> Node | None:
        node = super().compose_document()
        _check_expanded_size(node)
        return node

    def compose_scalar_node(self, anchor: Any) -> ScalarNode:
        node = super().compose_scalar_node(anchor)
        if node.tag == _INT_TAG and _digit_count(node.value) > MAX_INTEGER_DIGITS:
            raise _LimitExceeded(_too_many_digits(node.value))
        return node


class _LimitExceeded(Exception):
    """A bound of the YAML or JSON loader was hit (turned into the caller's named error)."""


def _digit_count(text: str) -> int:
    return sum(character.isdigit() for character in text)


def _too_many_digits(text: str) -> str:
    return f"an integer of {_digit_count(text)} digits (at most {MAX_INTEGER_DIGITS})"


def _json_int(text: str) -> int:
    if len(text) > MAX_INTEGER_DIGITS + 1:  # a sign and MAX_INTEGER_DIGITS digits
        raise _LimitExceeded(_too_many_digits(text))
    return int(text)


def _children(node: Node | None) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [item for pair in node.value for item in pair]
    return []


def _check_expanded_size(root: Node | None) -> None:
    """Refuse a node graph whose alias-expanded tree is larger than MAX_DOCUMENT_NODES nodes,
    deeper than MAX_NESTING_DEPTH, or recursive (an alias inside its own anchor). Iterative and
    memoised by node identity: linear in the composed (not the expanded) size.
    """
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Node | None, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            kids = _children(node)
            size[key] = 1 + sum(size[id(k)] for k in kids)
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)
            on_path.discard(key)
            if size[key] > MAX_DOCUMENT_NODES:
                raise _LimitExceeded(
                    f"more than {MAX_DOCUMENT_NODES} nodes with its aliases expanded"
                )
            if depth[key] > MAX_NESTING_DEPTH:
                raise _LimitExceeded(
                    f"nested deeper than {MAX_NESTING_DEPTH} levels (aliases expanded)"
                )
            continue
        if key in size:
            continue
        if key in on_path:
            raise _LimitExceeded("recursive (an alias refers to a node that contains it)")
        if not isinstance(node, CollectionNode):
            size[key], depth[key] = 1, 1
            continue
        on_path.add(key)
        stack.append((node, True))
        stack.extend((child, False) for child in _children(node) if id(child) not in size)


class BoundedSafeLoader(_BoundedComposer, _EventParser, SafeConstructor, Resolver):
    """A safe YAML loader (plain data only) with the bounds of :class:`_BoundedComposer`."""

    def __init__(self, stream: str | bytes) -> None:
        _EventParser.__init__(self, stream)
        _BoundedComposer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)


def load_yaml(text: str, what: str, error: type[ModquadError]) -> Any:
    """Parse one YAML document with :class:`BoundedSafeLoader`; raises ``error`` naming
    ``what`` (e.g. the path) for invalid YAML or a document over a bound.
    """
    loader = BoundedSafeLoader(text)
    try:
        return loader.get_single_data()
    except _LimitExceeded as reason:
        raise error(f"{what} is refused: {reason}") from None
    except yaml.YAMLError as failure:
        first = str(failure).splitlines()[0] if str(failure) else type(failure).__name__
        raise error(f"{what} is not valid YAML: {first[:200]}") from None
    except (ValueError, OverflowError, RecursionError) as failure:  # e.g. a 10^5-digit integer
        raise error(
            f"{what} is not usable YAML: {type(failure).__name__}: {str(failure)[:120]}"
        ) from None
    finally:
        loader.dispose()


_OPEN = np.frombuffer(b"[{", dtype=np.uint8)
_CLOSE = np.frombuffer(b"]}", dtype=np.uint8)


def json_nesting_depth(text: str) -> int:
    """Deepest bracket nesting of a JSON text, ignoring brackets inside strings (vectorised)."""
    data = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    if data.size == 0:
        return 0
    # Characters inside strings: between an unescaped quote and the next one.
    backslash = data == ord("\\")
    escaped = np.zeros(data.size, dtype=bool)
    if backslash.any():
        # A character is escaped when an odd run of backslashes precedes it.
        run = np.zeros(data.size, dtype=np.int64)
        indices = np.flatnonzero(backslash)
        # Runs of consecutive backslashes: length of the run ending at each backslash.
        starts = np.r_[True, np.diff(indices) != 1]
        run_id = np.cumsum(starts) - 1
        first = indices[starts][run_id]
        run[indices] = indices - first + 1
        escaped[1:] = (run[:-1] % 2) == 1
    quote_mark = (data == ord('"')) & ~escaped
    inside = (np.cumsum(quote_mark) % 2) == 1  # a quote opens (inside) or closes (outside)
    inside &= ~quote_mark
    step = np.isin(data, _OPEN).astype(np.int64) - np.isin(data, _CLOSE).astype(np.int64)
    step[inside] = 0
    return int(np.max(np.cumsum(step), initial=0))


def load_json(text: str, what: str, error: type[ModquadError]) -> Any:
    """Parse JSON after checking its nesting depth; raises ``error`` naming ``what``."""
    if json_nesting_depth(text) > MAX_NESTING_DEPTH:
        raise error(f"{what} is refused: nested deeper than {MAX_NESTING_DEPTH} levels")
    try:
        return json.loads(text, parse_int=_json_int)
    except _LimitExceeded as reason:
        raise error(f"{what} is refused: {reason}") from None
    except json.JSONDecodeError as failure:
        raise error(f"{what} is not valid JSON: {str(failure)[:200]}") from None
    except (ValueError, OverflowError, RecursionError) as failure:  # e.g. a 10^5-digit integer
        raise error(
            f"{what} is not usable JSON: {type(failure).__name__}: {str(failure)[:120]}"
        ) from None


#: Entry of an allowed-directory list that stands for an installed package's share directory.
PACKAGE_PREFIX = "package://"


def confine_path(path: str, allowed: list[Path], error: type[ModquadError]) -> Path:
    """``path`` resolved (symlinks followed, relative to the working directory) if it lies inside
    one of the ``allowed`` directories (resolved the same way), else ``error``.

    The refusal is the same whether or not ``path`` exists, and nothing outside is opened, so a
    caller learns nothing about files outside the allowed directories.
    """
    refusal = error(
        f"structure_file {quote(path)} is not inside an allowed directory "
        f"({', '.join(display_path(d) for d in allowed) or 'none configured'}); files elsewhere "
        "are not opened"
    )
    try:
        resolved = Path(path).expanduser().resolve()
        roots = [Path(d).resolve() for d in allowed]
    except (OSError, RuntimeError, ValueError):  # a symlink loop, a NUL byte
        raise refusal from None
    if not any(resolved == root or root in resolved.parents for root in roots):
        raise refusal
    return resolved
