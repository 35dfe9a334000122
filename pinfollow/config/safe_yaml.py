"""YAML text from files and the command line, parsed with bounds a hostile text cannot pass.

Every YAML pinfollow reads (config files, a run folder's ``config.yaml``, the values of
``--set``, ``--grid`` and ``--reference``) goes through :func:`load_yaml`. It is
``yaml.safe_load`` (no Python tags, no code) with these differences:

* **Size:** at most :data:`MAX_YAML_BYTES` of text.
* **Nesting:** at most :data:`MAX_DEPTH` levels of mappings and lists (deeper text made
  PyYAML's composer overflow the stack). Checked on the event stream, which PyYAML
  parses without recursion, before any node is built.
* **Aliases** (``&a`` / ``*a``): the document, with every alias expanded, may hold at most
  :data:`MAX_ALIAS_NODES` values more than its text writes out (a few hundred bytes of
  nested aliases otherwise expand to gigabytes when the config is copied or dumped). An
  alias inside its own anchor (a recursive structure) is refused.
* **Duplicate keys** are an error naming the key and both lines (PyYAML keeps the last).
  Keys brought in by a merge (``<<: *base``) may be overridden, as YAML intends.
* **Keys** are plain scalars (no mappings or lists as keys) of at most
  :data:`MAX_KEY_CHARS` characters.
* **Numbers:** ``1e-3``, ``1E5``, ``-2e-3``, ``+1e3`` (no dot) and ``-.5`` (a sign
  before the dot) are floats, as a user means them and YAML 1.2 reads them (YAML 1.1 reads
  them as strings); a quoted ``'1e-3'`` stays a string. An
  integer literal of more than :data:`MAX_INT_DIGITS` digits is an error (it overflowed
  float conversion later), and so is a float literal beyond the float range (``1e999``
  would silently become ``inf``; ``.inf`` says so explicitly).
* **YAML 1.1's surprises** (:func:`yaml11_surprise`): a plain (unquoted) scalar that YAML
  1.1 (PyYAML) and YAML 1.2 read as different values, or as a number other than the
  decimal one a reader sees, is an error that says how to write it: base 60 (``1:30``
  is 90 in YAML 1.1), leading zeros (``010`` is octal 8 in YAML 1.1, 10 in YAML 1.2;
  ``08`` is a string in YAML 1.1), ``0x``, ``0o`` and ``0b`` forms, ``_`` between digits
  (``1_000``), and the booleans ``yes``, ``no``, ``on``, ``off`` (strings in YAML 1.2).
  Numbers are written in decimal (``10``, ``-2.5``, ``.5``, ``1e-3``); ``true`` and
  ``false`` are the booleans; quoted, any of these texts stays a string.
  :class:`BoundedDumper` quotes every string these rules would refuse or read as another
  value, so what pinfollow writes reads back equal.

Each refusal is a :class:`~pinfollow.errors.ConfigError` naming the file, the dotted key
(as far as the text got) and the line.
"""

from __future__ import annotations

import math
import re
from typing import Any

import yaml
from yaml.events import (
    AliasEvent,
    CollectionEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceStartEvent,
)
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from ..errors import ConfigError

#: Most characters of YAML text read [characters]. A config is a few kilobytes.
MAX_YAML_BYTES = 4 * 1024 * 1024
#: Most levels of nested mappings and lists (a config needs about 5).
MAX_DEPTH = 64
#: Most values aliases may add to what the text writes out.
MAX_ALIAS_NODES = 100_000
#: Most digits of an integer literal (2**64 has 20).
MAX_INT_DIGITS = 40
#: Most characters of a key.
MAX_KEY_CHARS = 256

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"
_BOOL_TAG = "tag:yaml.org,2002:bool"
_STR_TAG = "tag:yaml.org,2002:str"
_INF_LITERAL = re.compile(r"^[-+]?\.(inf|Inf|INF)$")
#: Floats YAML 1.1 reads as strings: with an exponent it needs a dot and a sign (1.0e+3),
#: and a leading dot takes no sign (-.5); YAML 1.2 and every language read these as numbers.
_EXPONENT_FLOAT = re.compile(
    r"^(?:[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+|[-+]\.[0-9_]+)$"
)
#: An integer as everyone reads it: decimal digits without a leading zero.
_DECIMAL_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
#: Digits with a leading zero: octal in YAML 1.1 (``010`` = 8), a string there with an 8
#: or a 9 (``08``), decimal in YAML 1.2.
_LEADING_ZERO = re.compile(r"^[-+]?0[0-9_]+$")
#: YAML 1.2's octal form (``0o17`` = 15), a string in YAML 1.1.
_OCTAL_12 = re.compile(r"^[-+]?0o[0-7]+$")
#: Booleans of YAML 1.1 only (YAML 1.2 reads them as strings).
_YAML11_BOOLS = frozenset(
    v for w in ("yes", "no", "on", "off") for v in (w, w.capitalize(), w.upper())
)


class BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-3`` (exponent, no dot) as a float."""


BoundedLoader.add_implicit_resolver(_FLOAT_TAG, _EXPONENT_FLOAT, list("-+.0123456789"))


class BoundedDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes a string :class:`BoundedLoader` would not read back.

    A string such as ``'1e-3'`` (a float for :class:`BoundedLoader`), ``'08'`` or
    ``'0o17'`` (refused as YAML 1.1 surprises) is written in quotes.
    """


BoundedDumper.add_implicit_resolver(_FLOAT_TAG, _EXPONENT_FLOAT, list("-+.0123456789"))
BoundedDumper.add_implicit_resolver(_INT_TAG, _LEADING_ZERO, list("-+0"))
BoundedDumper.add_implicit_resolver(_INT_TAG, _OCTAL_12, list("-+0"))


def dump_yaml(data: Any) -> str:
    """YAML text of plain values that :func:`load_yaml` reads back equal (block style)."""
    return yaml.dump(data, Dumper=BoundedDumper, sort_keys=False, default_flow_style=None)


def load_yaml(text: str, *, file: str | None = None, key: str | None = None) -> Any:
    """Parse one YAML document within the bounds of this module.

    Args:
        text: The YAML text.
        file: The file it came from, named in errors (``None`` for the command line).
        key: The dotted key the text is the value of (a ``--set`` value), prefixed to the
            keys named in errors.

    Returns:
        The document as plain Python values (``None`` for an empty text).

    Raises:
        ConfigError: The text is not valid YAML, passes one of the bounds above, or has a
            duplicate key.
    """
    try:
        return _load(text, file, key)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"not valid YAML{where}: {problem}", key, file) from None


def yaml_value(text: str, *, key: str, flag: str) -> Any:
    """A command-line value (``--set KEY=TEXT``) as YAML, or the text itself when it is not YAML.

    Args:
        text: What follows ``=``.
        key: The dotted key it sets.
        flag: The option, named in errors (``--set``).

    Raises:
        ConfigError: The text is YAML but passes a bound of :func:`load_yaml`.
    """
    if not text.strip():
        return None
    try:
        return _load(text, None, key)
    except yaml.YAMLError:
        return text.strip()
    except ConfigError as exc:
        raise ConfigError(f"{flag} {key}=...: {exc.problem}", exc.key) from None


def _load(text: str, file: str | None, key: str | None) -> Any:
    """:func:`load_yaml`, YAML syntax errors left as ``yaml.YAMLError``."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(
            f"{len(text)} characters of YAML; at most {MAX_YAML_BYTES} are read", key, file
        )
    _check_events(text, file, key)
    loader = BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_nodes(loader, node, file, key)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _dotted(base: str | None, parts: list[str]) -> str | None:
    """``base`` and the path parts as one dotted key (``task.targets[0]``)."""
    out = base or ""
    for i, part in enumerate(parts):
        if not part:
            break
        if i == 12:
            return out + "..."
        out = out + part if part.startswith("[") else (f"{out}.{part}" if out else part)
    return out or None


def _check_events(text: str, file: str | None, base: str | None) -> None:
    """Depth and key shape, on the event stream (no recursion, nothing built)."""
    # one frame per open collection: [is a mapping, a key comes next, items done]
    frames: list[list[Any]] = []
    path: list[str] = []

    def fail(problem: str, event: Any) -> ConfigError:
        line = event.start_mark.line + 1
        return ConfigError(f"{problem} (line {line})", _dotted(base, path), file)

    for event in yaml.parse(text, Loader=BoundedLoader):
        frame = frames[-1] if frames else None
        if (
            frame is not None
            and frame[0]
            and frame[1]
            and not isinstance(event, CollectionEndEvent)
        ):
            if not isinstance(event, ScalarEvent):
                raise fail(
                    "a key must be a plain name or number, not a list, mapping or alias", event
                )
            if len(event.value) > MAX_KEY_CHARS:
                raise fail(
                    f"a key of {len(event.value)} characters (at most {MAX_KEY_CHARS})", event
                )
            frame[1] = False
            path[-1] = event.value
            continue
        if isinstance(event, (MappingStartEvent, SequenceStartEvent)):
            if len(frames) >= MAX_DEPTH:
                raise fail(f"nested more than {MAX_DEPTH} levels deep", event)
            mapping = isinstance(event, MappingStartEvent)
            frames.append([mapping, mapping, 0])
            path.append("" if mapping else "[0]")
            continue
        if isinstance(event, CollectionEndEvent):
            frames.pop()
            path.pop()
        elif not isinstance(event, (ScalarEvent, AliasEvent)):
            continue  # stream and document events
        if frames:  # a value of the enclosing collection is done
            parent = frames[-1]
            if parent[0]:
                parent[1] = True
            else:
                parent[2] += 1
                path[-1] = f"[{parent[2]}]"


def _check_nodes(loader: BoundedLoader, root: Node, file: str | None, base: str | None) -> None:
    """Aliases, duplicate keys and number literals, visiting each node once (no recursion)."""
    written = 0  # nodes as the text writes them (each node once)
    expanded: dict[int, int] = {}  # node id → values it stands for, aliases expanded
    open_ids: set[int] = set()
    where: dict[int, str | None] = {id(root): base}
    top_sizes: list[tuple[int, str | None]] = []
    # (node, children visited?) — post-order on an explicit stack
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        if done:
            open_ids.discard(nid)
            kids = _children(node)
            expanded[nid] = 1 + sum(expanded[id(k)] for k in kids)
            continue
        if nid in expanded:
            continue
        if nid in open_ids:
            line = node.start_mark.line + 1
            raise ConfigError(
                f"an alias refers to the anchor it is inside (a recursive structure, line {line})",
                where.get(nid),
                file,
            )
        written += 1
        key = where.get(nid)
        if isinstance(node, ScalarNode):
            _check_scalar(node, key, file)
            expanded[nid] = 1
            continue
        open_ids.add(nid)
        stack.append((node, True))
        if isinstance(node, MappingNode):
            _check_mapping(loader, node, key, file)
            for k, v in node.value:
                name = str(k.value) if isinstance(k, ScalarNode) else "?"
                sub = f"{key}.{name}" if key else name
                where.setdefault(id(k), sub)
                where.setdefault(id(v), sub)
                if node is root:
                    top_sizes.append((id(v), sub))
                stack.extend(((k, False), (v, False)))
        else:
            for i, child in enumerate(node.value):
                sub = f"{key or ''}[{i}]"
                where.setdefault(id(child), sub)
                stack.append((child, False))
    total = expanded[id(root)]
    if total > written + MAX_ALIAS_NODES:
        culprit = max(top_sizes, default=(id(root), base), key=lambda t: expanded[t[0]])
        raise ConfigError(
            f"its aliases (&anchor / *alias) expand to {_count(total)} values, "
            f"{_count(total - written)} more than the text writes out (at most "
            f"{MAX_ALIAS_NODES:,} more are accepted)",
            culprit[1],
            file,
        )


def _children(node: Node) -> list[Node]:
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, SequenceNode):
        return list(node.value)
    return []


def _count(n: int) -> str:
    return f"{n:,}" if n < 10**12 else f"{float(n):.3g}"


def yaml11_surprise(node: ScalarNode) -> str | None:
    """What is wrong with a plain scalar YAML 1.1 and YAML 1.2 read differently, or ``None``.

    The forms (see the module docstring): base 60, leading zeros, ``0x``/``0o``/``0b``,
    ``_`` between digits, the booleans ``yes``/``no``/``on``/``off``. Quoted scalars
    are strings and never refused.

    Returns:
        The problem and how to write the value, without the line.
    """
    if node.style is not None:  # quoted (or a block scalar): a string as written
        return None
    text = node.value
    quote = f"or quote it ('{text}') for the text"
    if node.tag == _BOOL_TAG and text in _YAML11_BOOLS:
        flag = str(text.lower() in ("yes", "on")).lower()
        return (
            f"{text} is the boolean {flag} in YAML 1.1 but a string in YAML "
            f"1.2; write {flag} for the boolean, {quote}"
        )
    if node.tag not in (_INT_TAG, _FLOAT_TAG, _STR_TAG):
        return None
    if node.tag == _STR_TAG:
        if _OCTAL_12.match(text):
            return (
                f"{text} is the octal number {int(text, 8)} in YAML 1.2 but a string in YAML "
                f"1.1; numbers are written in decimal: write {int(text, 8)}, {quote}"
            )
        if _LEADING_ZERO.match(text) and "_" not in text:
            return (
                f"{text} has a leading zero: YAML 1.2 reads it as {int(text, 10)}, YAML 1.1 "
                f"as a string; write {int(text, 10)}, {quote}"
            )
        return None
    if node.tag == _INT_TAG and _DECIMAL_INT.match(text):
        return None
    plain = text.replace("_", "")
    sign = -1 if plain.startswith("-") else 1
    digits = plain.lstrip("-+")
    if ":" in text:
        seconds = 0.0
        for part in digits.split(":"):
            seconds = 60 * seconds + float(part)
        value = sign * seconds
        number = f"{int(value)}" if node.tag == _INT_TAG else repr(value)
        return (
            f"{text} is a base-60 number in YAML 1.1 (read as {number}) but a string in "
            f"YAML 1.2; write {number} for that number, {quote}"
        )
    if node.tag == _FLOAT_TAG:
        if "_" in text:
            return (
                f"{text} has '_' between its digits (YAML 1.1 drops them, YAML 1.2 reads "
                f"a string); write {plain}, {quote}"
            )
        return None
    bases = {"0x": (16, "hexadecimal"), "0o": (8, "octal"), "0b": (2, "binary")}
    base, name = bases.get(digits[:2].lower(), (0, ""))
    if base:
        value = sign * int(digits[2:], base)
        return (
            f"{text} is the {name} number {value}; numbers are written in decimal: write "
            f"{value}, {quote}"
        )
    if "_" in text and not _LEADING_ZERO.match(text):
        return (
            f"{text} has '_' between its digits (YAML 1.1 drops them, YAML 1.2 reads a "
            f"string); write {plain}, {quote}"
        )
    octal = sign * int(digits, 8)
    decimal = sign * int(digits, 10)
    if octal == decimal:
        return f"{text} has a leading zero; write {decimal} without it, {quote}"
    return (
        f"{text} has a leading zero, which makes it the octal number {octal} in YAML 1.1 "
        f"(YAML 1.2 reads {decimal}); write {decimal} (or {octal} for the octal value) "
        "without the leading zero"
    )


def _check_scalar(node: ScalarNode, key: str | None, file: str | None) -> None:
    """YAML 1.1 surprises, integer literals of bounded length, floats inside the float range."""
    line = node.start_mark.line + 1
    numeric = node.tag == _INT_TAG or (
        node.tag == _STR_TAG
        and node.style is None
        and bool(_LEADING_ZERO.match(node.value) or _OCTAL_12.match(node.value))
    )
    if numeric:
        digits = sum(c.isalnum() for c in node.value)
        if digits > MAX_INT_DIGITS:
            raise ConfigError(
                f"an integer literal of {digits} digits (line {line}); at most "
                f"{MAX_INT_DIGITS} digits are accepted (write a large number as a float, "
                "e.g. 1.0e+30)",
                key,
                file,
            )
    surprise = yaml11_surprise(node)
    if surprise is not None:
        raise ConfigError(f"{surprise} (line {line})", key, file)
    if node.tag == _FLOAT_TAG:
        text = node.value.replace("_", "")
        if ":" not in text and not _INF_LITERAL.match(text):
            try:
                value = float(text)
            except ValueError:
                return  # .nan and its spellings
            if math.isinf(value):
                raise ConfigError(
                    f"the number {node.value[:40]} is beyond the float range (about "
                    f"1.8e308, line {line}); write .inf for an infinite value",
                    key,
                    file,
                )


def _check_mapping(
    loader: BoundedLoader, node: MappingNode, key: str | None, file: str | None
) -> None:
    """Duplicate keys among the ones the mapping writes (merged keys may be overridden)."""
    seen: dict[Any, int] = {}
    for k, _ in node.value:
        if not isinstance(k, ScalarNode):
            line = k.start_mark.line + 1
            raise ConfigError(
                f"a key must be a plain name or number, not a list or mapping (line {line})",
                key,
                file,
            )
        if k.tag == _MERGE_TAG:
            continue
        _check_scalar(k, key, file)
        name = loader.construct_object(k)
        try:
            first = seen.get(name)
        except TypeError:  # an unhashable key value
            first = None
        line = k.start_mark.line + 1
        if first is not None:
            dotted = f"{key}.{k.value}" if key else str(k.value)
            raise ConfigError(
                f"duplicate key {k.value!r} on lines {first} and {line} (YAML would keep "
                "the last one silently; give each key once)",
                dotted,
                file,
            )
        try:
            seen[name] = line
        except TypeError:
            pass
