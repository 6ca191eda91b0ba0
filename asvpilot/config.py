"""Strict configuration loading: YAML into frozen, keyword-only dataclasses.

Every config object in asvpilot and the simulator is a frozen dataclass whose fields carry
their documentation, unit and allowed range in ``dataclasses.field(metadata=...)`` (see
:func:`param`). :func:`load_dataclass` turns a parsed YAML mapping into such an object and
rejects, with one :class:`ConfigError` naming the file, the key and what was expected:

- unknown keys (with the allowed ones listed),
- wrong types (``"3"`` where a number is expected, a bool where an int is expected, ...),
- out-of-range values and wrong-length vectors,
- duplicate keys in the YAML file itself (PyYAML silently keeps the last one otherwise),
- NaN anywhere a number is expected, and infinities unless a key allows them,
- files that could hurt the loader: not a regular file, larger than 1 MiB, anchors and
  aliases (alias bombs), nesting deeper than 64 levels (see :func:`load_yaml_file`).

:func:`describe` walks the same metadata to produce the schema documentation, so the docs
cannot drift from the code (a test regenerates ``docs/config.md`` and compares).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import math
import os
import re
import stat
import types
import typing
import weakref
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

T = TypeVar("T")

__all__ = [
    "ConfigError",
    "Ctx",
    "NotRegularFileError",
    "describe",
    "given_keys",
    "load_dataclass",
    "load_with_overrides",
    "load_yaml_file",
    "param",
    "read_regular_file",
]


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range.

    Attributes
    ----------
    source : str
        The file (or other origin) the value came from.
    key : str
        Dotted path of the offending key, e.g. ``controllers[0].gains.K_c``.
    expected : str
        What would have been accepted.
    """

    def __init__(self, source: str, key: str, expected: str, got: Any = dataclasses.MISSING):
        self.source = source
        self.key = key
        self.expected = expected
        msg = f"{source}: {key}: expected {expected}" if key else f"{source}: expected {expected}"
        if got is not dataclasses.MISSING:
            shown = repr(got)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            msg += f", got {shown}"
        super().__init__(msg)


def param(
    default: Any = dataclasses.MISSING,
    *,
    doc: str,
    unit: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    parse: Callable[[Any, Ctx], Any] | None = None,
    type_doc: str | None = None,
    default_factory: Callable[[], Any] | None = None,
    allow_inf: bool = False,
) -> Any:
    """A dataclass field with documentation, unit and range used by the loader and the docs.

    ``parse`` replaces the type-driven conversion with a custom one (it receives the raw YAML
    value and a context whose :meth:`Ctx.fail` raises a :class:`ConfigError`).
    """
    meta = {
        "doc": doc,
        "unit": unit,
        "ge": ge,
        "gt": gt,
        "le": le,
        "lt": lt,
        "parse": parse,
        "allow_inf": allow_inf,
        "type_doc": type_doc,
    }
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclasses.dataclass(frozen=True)
class Ctx:
    """Where a value being parsed comes from (file and dotted key): what a custom ``parse``
    of :func:`param` is given, so that its errors name the file and the key."""

    source: str
    key: str

    def child(self, name: str | int) -> Ctx:
        if isinstance(name, int):
            return Ctx(self.source, f"{self.key}[{name}]")
        return Ctx(self.source, f"{self.key}.{name}" if self.key else name)

    def fail(self, expected: str, got: Any = dataclasses.MISSING) -> typing.NoReturn:
        raise ConfigError(self.source, self.key, expected, got)


MAX_CONFIG_BYTES = 1 << 20
"""Largest configuration file accepted [bytes]; ours are a few KB."""
MAX_YAML_DEPTH = 64
"""Deepest nesting of mappings / lists accepted (ours nest 4 levels)."""


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate mapping keys, anchors / aliases and deep nesting.

    Aliases are what make a few hundred bytes stand for gigabytes ("billion laughs"): PyYAML
    shares the aliased objects, but anything that walks the value expands it (a 412-byte
    bomb under ``name:`` took 94 s and 5.9 GB in the repr of our own type error). PyYAML
    also composes nested nodes recursively, so tens of thousands of levels end in a
    RecursionError. Neither has a use in our configuration, so both are refused while the
    document is scanned and composed, before anything is built.
    """

    _depth = 0

    def fetch_flow_collection_start(self, TokenClass: Any) -> None:
        # The scanner reads ahead through "[[[[..." before the composer sees a node (and
        # spends quadratic time on its simple-key bookkeeping doing so): stop it here.
        if self.flow_level >= MAX_YAML_DEPTH:
            raise yaml.scanner.ScannerError(
                None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels", self.get_mark()
            )
        super().fetch_flow_collection_start(TokenClass)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()  # type: ignore[no-untyped-call]
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(
                None,
                None,
                "found an anchor or alias (&, *, <<: not allowed in config files)",
                event.start_mark,
            )
        if self._depth >= MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels", event.start_mark
            )
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class NotRegularFileError(OSError):
    """The path names a device, FIFO, socket or directory, not a regular file."""


def read_regular_file(path: str | Path, limit: int) -> tuple[bytes, os.stat_result]:
    """Read at most ``limit + 1`` bytes of a regular file, safely for hostile paths.

    Opened non-blocking so that a FIFO cannot hang us and checked with fstat before anything
    is read, so that a device (``/dev/zero``) never is. A result longer than ``limit`` means
    the file is too large. Returns the bytes and the file's fstat (its mode, for callers
    that check permissions). Used for config files and signing keys.

    Raises
    ------
    NotRegularFileError
        The path is not a regular file.
    OSError
        It cannot be opened or read (FileNotFoundError when it does not exist).
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFileError(f"{path} is not a regular file")
        data = b""
        while len(data) <= limit:
            chunk = os.read(fd, limit + 1 - len(data))
            if not chunk:
                break
            data += chunk
        return data, st
    finally:
        os.close(fd)


def _read_config_bytes(p: Path) -> bytes:
    """The file's bytes (see :func:`read_regular_file`), or a :class:`ConfigError`."""
    try:
        data, _st = read_regular_file(p, MAX_CONFIG_BYTES)
    except FileNotFoundError:
        raise ConfigError(str(p), "", "an existing YAML file (file not found)") from None
    except NotRegularFileError:
        raise ConfigError(
            str(p), "", "a regular YAML file (not a device, FIFO or directory)"
        ) from None
    except OSError as exc:
        raise ConfigError(str(p), "", f"a readable YAML file ({exc.strerror})") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(str(p), "", f"a YAML file of at most {MAX_CONFIG_BYTES} bytes")
    return data


def load_yaml_file(path: str | Path) -> Any:
    """Parse a YAML file strictly; every problem becomes one :class:`ConfigError`.

    Refused: a missing or unreadable file, anything but a regular file, more than
    :data:`MAX_CONFIG_BYTES`, text that is not UTF-8, invalid YAML, duplicate keys,
    anchors / aliases and nesting deeper than :data:`MAX_YAML_DEPTH`.
    """
    p = Path(path)
    data = _read_config_bytes(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            str(p), "", f"a UTF-8 text file (bad byte at offset {exc.start})"
        ) from None
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        where = ""
        mark = getattr(exc, "problem_mark", None)
        if mark is not None:
            where = f" (line {mark.line + 1}, column {mark.column + 1})"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(str(p), "", f"valid YAML{where}: {problem}") from None
    except RecursionError:  # a nesting the depth limit did not see (defence in depth)
        raise ConfigError(str(p), "", f"nesting of at most {MAX_YAML_DEPTH} levels") from None


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if tp is float:
        return "number"
    if tp is int:
        return "integer"
    if tp is bool:
        return "true/false"
    if tp is str:
        return "string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_plural(_type_name(args[0]))}"
        return f"list of {len(args)} {_plural(_type_name(args[0]))}"
    if origin in (Union, types.UnionType):
        members = [a for a in get_args(tp) if a is not type(None)]
        tags = [
            t for a in members if dataclasses.is_dataclass(a) for t in (_discriminator(a) or ())
        ]
        if len(members) > 1 and len(tags) == len(members):
            inner = "mapping with type " + " / ".join(repr(t) for t in tags)
        else:
            inner = " or ".join(_type_name(a) for a in members)
        return f"{inner} or null" if len(members) < len(get_args(tp)) else inner
    if origin is dict:
        return f"mapping of string to {_type_name(get_args(tp)[1])}"
    if dataclasses.is_dataclass(tp):
        return "mapping"
    return getattr(tp, "__name__", str(tp))


def _plural(name: str) -> str:
    for word in ("number", "integer", "string", "mapping"):
        if name.startswith(word):
            return word + "s" + name[len(word) :]
    return name


def _range_text(meta: Mapping[str, Any]) -> str:
    parts = []
    if meta.get("gt") is not None:
        parts.append(f"> {meta['gt']:g}")
    if meta.get("ge") is not None:
        parts.append(f">= {meta['ge']:g}")
    if meta.get("lt") is not None:
        parts.append(f"< {meta['lt']:g}")
    if meta.get("le") is not None:
        parts.append(f"<= {meta['le']:g}")
    return " and ".join(parts)


def _check_number(value: float, meta: Mapping[str, Any], ctx: Ctx) -> None:
    rng = _range_text(meta)
    if not math.isfinite(value) and not (meta.get("allow_inf") and not math.isnan(value)):
        ctx.fail(f"a finite number{' ' + rng if rng else ''}", value)
    gt, ge, lt, le = meta.get("gt"), meta.get("ge"), meta.get("lt"), meta.get("le")
    if (
        (gt is not None and not value > gt)
        or (ge is not None and not value >= ge)
        or (lt is not None and not value < lt)
        or (le is not None and not value <= le)
    ):
        ctx.fail(f"a number {rng}", value)


@functools.cache
def _hints(cls: Any) -> dict[str, Any]:
    """``typing.get_type_hints`` once per class (it dominated loading: the sweep loads a
    scenario per sample)."""
    return get_type_hints(cls)


def _discriminator(cls: Any) -> tuple[str, ...] | None:
    hints = _hints(cls)
    tp = hints.get("type")
    if tp is not None and get_origin(tp) is Literal:
        return tuple(get_args(tp))
    return None


def _convert(tp: Any, value: Any, ctx: Ctx, meta: Mapping[str, Any]) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        if len(non_none) > 1 and all(dataclasses.is_dataclass(a) for a in non_none):
            return _convert_tagged(non_none, value, ctx)
        if len(non_none) == 1:
            return _convert(non_none[0], value, ctx, meta)
        for a in non_none:
            with contextlib.suppress(ConfigError):
                return _convert(a, value, ctx, meta)
        ctx.fail(_type_name(tp) + (f" ({_range_text(meta)})" if _range_text(meta) else ""), value)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            ctx.fail("true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            ctx.fail("an integer" + (f" {_range_text(meta)}" if _range_text(meta) else ""), value)
        _check_number(float(value), meta, ctx)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            ctx.fail("a number" + (f" {_range_text(meta)}" if _range_text(meta) else ""), value)
        _check_number(float(value), meta, ctx)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            ctx.fail("a string", value)
        return value
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            ctx.fail("one of " + ", ".join(repr(c) for c in choices), value)
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            ctx.fail(_type_name(tp), value)
        if len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                ctx.fail(f"{_type_name(tp)} (got {len(value)} items)", value)
            item_types = list(args)
        return tuple(
            _convert(t, v, ctx.child(i), meta)
            for i, (t, v) in enumerate(zip(item_types, value, strict=True))
        )
    if origin is dict:
        _key_t, val_t = get_args(tp)
        if not isinstance(value, Mapping):
            ctx.fail(_type_name(tp), value)
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                ctx.fail("string keys", k)
            out[k] = _convert(val_t, v, ctx.child(k), meta)
        return out
    if dataclasses.is_dataclass(tp):
        if _discriminator(tp) is not None and _type_required(tp):
            return _convert_tagged([tp], value, ctx)
        return _load(tp, value, ctx)
    raise TypeError(f"config type {tp!r} at {ctx.key} is not supported")  # programming error


def _type_required(cls: Any) -> bool:
    """A tagged config class whose ``type`` has a default may omit it."""
    f = next(f for f in dataclasses.fields(cls) if f.name == "type")
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _convert_tagged(classes: list[Any], value: Any, ctx: Ctx) -> Any:
    by_tag: dict[str, Any] = {}
    for cls in classes:
        tags = _discriminator(cls)
        if tags is None:
            raise TypeError(f"{cls.__name__} needs a 'type: Literal[...]' field")
        for t in tags:
            by_tag[t] = cls
    if not isinstance(value, Mapping):
        ctx.fail("a mapping with a 'type' key", value)
    tag = value.get("type")
    if tag not in by_tag:
        ctx.child("type").fail("one of " + ", ".join(repr(t) for t in by_tag), tag)
    return _load(by_tag[tag], value, ctx)


def _reject_non_finite(value: Any, ctx: Ctx, *, allow_inf: bool) -> None:
    """Fail on a NaN (or, unless allowed, an infinity) anywhere in a raw YAML value."""
    if isinstance(value, float) and not math.isfinite(value):
        if math.isnan(value) or not allow_inf:
            ctx.fail("a finite number", value)
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _reject_non_finite(v, ctx.child(i), allow_inf=allow_inf)
    elif isinstance(value, Mapping):
        for k, v in value.items():
            _reject_non_finite(v, ctx.child(str(k)), allow_inf=allow_inf)


def _load(cls: Any, data: Any, ctx: Ctx) -> Any:
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        ctx.fail(f"a mapping (keys: {', '.join(f.name for f in dataclasses.fields(cls))})", data)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in fields:
            allowed = ", ".join(sorted(fields))
            ctx.child(str(key)).fail(f"a known key (unknown key; allowed here: {allowed})")
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        sub = ctx.child(name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                sub.fail(f"a value ({_type_name(hints[name])}; this key is required)")
            continue
        parse = f.metadata.get("parse")
        if parse is not None or hints[name] is Any:
            # custom parsers see the raw value: refuse NaN / inf here, once for all of them
            _reject_non_finite(data[name], sub, allow_inf=bool(f.metadata.get("allow_inf")))
        if parse is not None:
            kwargs[name] = parse(data[name], sub)
        else:
            kwargs[name] = _convert(hints[name], data[name], sub, f.metadata)
    try:
        obj = cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:  # cross-field checks in __post_init__
        ctx.fail(str(exc))
    # which keys the file gave (for printing the resolved configuration); changes no value
    # and adds nothing to the object (kept beside it, by identity, while it lives)
    with contextlib.suppress(TypeError):
        key = id(obj)

        def forget(_ref: weakref.ref[Any], k: int = key) -> None:
            _GIVEN.pop(k, None)

        _GIVEN[key] = (weakref.ref(obj, forget), frozenset(kwargs))
    return obj


_GIVEN: dict[int, tuple[weakref.ref[Any], frozenset[str]]] = {}


def given_keys(obj: Any) -> frozenset[str] | None:
    """The keys a config file gave for ``obj`` (loaded by :func:`load_dataclass`), or None
    for an object built in code (or by ``dataclasses.replace``)."""
    entry = _GIVEN.get(id(obj))
    if entry is None or entry[0]() is not obj:
        return None
    return entry[1]


def load_dataclass(cls: type[T], data: Any, *, source: str, key: str = "") -> T:
    """Build a config dataclass from parsed YAML, strictly.

    Parameters
    ----------
    cls : type
        A dataclass whose fields were declared with :func:`param`.
    data : Any
        The parsed YAML (usually a mapping).
    source : str
        The file name, used in error messages.
    key : str
        Dotted prefix for error messages when ``data`` is a sub-tree.

    Raises
    ------
    ConfigError
        On the first unknown key, wrong type, missing required key or out-of-range value.
    """
    result: T = _load(cls, data, Ctx(source, key))
    return result


_KEY_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\[\d+\]")


def split_key(key: str) -> list[str]:
    """``a.b[2].c`` -> ``["a", "b", "[2]", "c"]``; ValueError when ``key`` is not such a path."""
    tokens = _KEY_TOKEN.findall(key)
    if (
        not tokens
        or tokens[0].startswith("[")
        or "".join(t if t.startswith("[") else "." + t for t in tokens).lstrip(".") != key
    ):
        raise ValueError(f"a key path like plant.mass_scale or initial.eta[2], got {key!r}")
    return tokens


def _scalar_leaf(value: Any) -> bool:
    return isinstance(value, tuple) and all(
        isinstance(x, int | float | str | bool) and not dataclasses.is_dataclass(x) for x in value
    )


def _field_class(cls: Any, name: str) -> Any:
    """The dataclass a field holds (through Optional), or None (a union of several)."""
    tp = _hints(cls)[name]
    if get_origin(tp) in (Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        tp = options[0] if len(options) == 1 else None
    return tp if dataclasses.is_dataclass(tp) else None


def _patch(node: Any, obj: Any, cls: Any, tokens: list[str], value: Any, ctx: Ctx) -> None:
    """Write ``value`` at ``tokens`` into the raw ``node``, walking the loaded ``obj`` (or,
    where the file has nothing, the class ``cls``) beside it to check every key."""
    tok, rest = tokens[0], tokens[1:]
    if tok.startswith("["):
        i = int(tok[1:-1])
        sub = ctx.child(i)
        if not isinstance(node, list) or i >= len(node):
            length = len(node) if isinstance(node, list) else 0
            sub.fail(f"an existing list index (the list has {length} items)")
        if not rest:
            node[i] = value
            return
        item = obj[i] if isinstance(obj, tuple | list) and i < len(obj) else None
        _patch(node[i], item, type(item) if dataclasses.is_dataclass(item) else None, rest,
               value, sub)  # fmt: skip
        return
    sub = ctx.child(tok)
    if cls is None or not isinstance(node, dict):
        ctx.fail(f"a mapping to set {tok} in (write {ctx.key or 'it'} out in the file)")
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    if tok not in names:
        sub.fail(f"a known key (unknown key; allowed here: {', '.join(sorted(names))})")
    if not rest:
        node[tok] = value
        return
    child_obj = getattr(obj, tok, None) if obj is not None else None
    child_cls = type(child_obj) if dataclasses.is_dataclass(child_obj) else None
    if child_cls is None and child_obj is None:
        child_cls = _field_class(cls, tok)
    raw = node.get(tok)
    if rest[0].startswith("["):
        if not isinstance(raw, list):
            # a list of numbers the file leaves out or writes short (K_c: 8 for 3 values):
            # its loaded value, spelled out, is what the file means
            if not _scalar_leaf(child_obj):
                sub.fail("a list written out in the file (to set one of its items)", raw)
            raw = list(typing.cast(tuple[Any, ...], child_obj))
    elif raw is None:
        if child_cls is None:
            sub.fail("a mapping written out in the file (its type is not known here)")
        raw = {}
    node[tok] = raw
    _patch(raw, child_obj, child_cls, rest, value, sub)


def load_with_overrides(
    cls: type[T],
    data: Any,
    overrides: Mapping[str, Any],
    *,
    source: str,
    key: str = "",
    loaded: T | None = None,
) -> T:
    """Load ``data`` as :func:`load_dataclass` does, with each dotted key of ``overrides``
    (``plant.mass_scale``, ``initial.eta[2]``, ``disturbance[0].scale[1]``) set to its value
    first, as if the file said so. Strict: an unknown key, an index past a list's end or a
    value of the wrong type fails with a :class:`ConfigError` naming the key.

    A key inside a section the file leaves out starts that section empty (its defaults); an
    item of a list of numbers the file leaves out (or writes as one number) is set in the
    list's loaded value. ``loaded`` is ``data`` already loaded, if the caller has it.
    ``data`` itself is not modified.
    """
    base = loaded if loaded is not None else load_dataclass(cls, data, source=source, key=key)
    raw = patched_raw(data, overrides, source=source, key=key, loaded=base)
    return load_dataclass(cls, raw, source=source, key=key)


def patched_raw(
    data: Any, overrides: Mapping[str, Any], *, source: str, loaded: Any, key: str = ""
) -> Any:
    """The raw mapping :func:`load_with_overrides` loads (``loaded``: ``data`` loaded), to
    write it out as a file."""
    patched: Any = copy.deepcopy(data) if data is not None else {}
    ctx = Ctx(source, key)
    for path, value in overrides.items():
        try:
            tokens = split_key(path)
        except ValueError as exc:
            raise ConfigError(source, path, str(exc)[len("a key path ") :]) from None
        _patch(patched, loaded, type(loaded), tokens, value, ctx)
    return patched


@dataclasses.dataclass(frozen=True)
class SchemaRow:
    """One documented key of a config schema."""

    key: str
    type: str
    unit: str
    default: str
    doc: str


def _default_text(f: dataclasses.Field[Any]) -> str:
    if f.default is not dataclasses.MISSING:
        d = f.default
    elif f.default_factory is not dataclasses.MISSING:
        d = f.default_factory()
    else:
        return "required"
    if dataclasses.is_dataclass(d):
        return "see below"
    if isinstance(d, float) and math.isinf(d):
        return "inf" if d > 0 else "-inf"
    if d is None:
        return "null"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, tuple):
        return "[" + ", ".join(_default_text_value(x) for x in d) + "]"
    return _default_text_value(d)


def _default_text_value(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    if isinstance(x, tuple):
        return "[" + ", ".join(_default_text_value(v) for v in x) + "]"
    if isinstance(x, bool):
        return "true" if x else "false"
    return str(x)


def describe(cls: Any, prefix: str = "") -> Iterator[SchemaRow]:
    """Yield one :class:`SchemaRow` per key of ``cls`` and of its nested config classes."""
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        rng = _range_text(f.metadata)
        tname = (f.metadata.get("type_doc") or _type_name(tp)) + (f", {rng}" if rng else "")
        yield SchemaRow(
            key, tname, f.metadata.get("unit", ""), _default_text(f), f.metadata.get("doc", "")
        )
        nested = _nested_classes(tp)
        for sub in nested:
            tags = _discriminator(sub)
            label = f"{key}" + (f" (type: {tags[0]})" if tags and len(nested) > 1 else "")
            sub_prefix = f"{label}." if get_origin(tp) is not tuple else f"{label}[]."
            yield from describe(sub, sub_prefix)


def _nested_classes(tp: Any) -> list[Any]:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return [tp]
    if origin in (Union, types.UnionType, tuple):
        out: list[Any] = []
        for a in get_args(tp):
            if a is not Ellipsis:
                out.extend(_nested_classes(a))
        return out
    return []


def schema_markdown(cls: Any, title: str) -> str:
    """Render :func:`describe` as a Markdown table."""
    lines = [
        f"### {title}",
        "",
        "| key | type | unit | default | meaning |",
        "|---|---|---|---|---|",
    ]
    for row in describe(cls):
        doc = row.doc.replace("|", "\\|")
        lines.append(f"| `{row.key}` | {row.type} | {row.unit} | {row.default} | {doc} |")
    return "\n".join(lines) + "\n"


def vector3(value: Any, ctx: Ctx) -> tuple[float, float, float]:
    """Parse a 3-vector given as a list of 3 numbers or one number (applied to every axis)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        v = float(value)
        if not math.isfinite(v):
            ctx.fail("a finite number or a list of 3 finite numbers", value)
        return (v, v, v)
    if isinstance(value, list | tuple) and len(value) == 3:
        out = []
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                ctx.child(i).fail("a finite number", x)
            out.append(float(x))
        return (out[0], out[1], out[2])
    ctx.fail("a number or a list of 3 numbers", value)
