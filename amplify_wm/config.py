"""Typed dataclass configs, YAML presets and dotted command-line overrides.

Every stage's config is a dataclass whose fields are documented and validated. A preset in
``configs/`` sets only what differs from the defaults. Command-line overrides name fields with
dots (``--tracks.tracker opencv``, ``--episodes 5``). An unknown key or a value of the wrong type
is an error that names the key; nothing is ignored silently. The fully resolved config is written
next to every output (``save_config``).

A preset may name one base preset, ``base: ../common/experiments.yaml``, relative to the file
that names it, and set only what differs: defaults <- the root base <- ... <- the preset <-
overrides. Between presets, mappings merge key by key at every depth (free ``dict`` fields too)
and lists and scalars replace the base's value whole; ``null`` replaces a mapping. Each file of
the chain is checked against the command's config on its own, so a typo, or a base whose keys
the command does not have (another command's preset), is an error naming that file; so are a
missing base and a cycle. ``show_config`` (``amplify-wm config show``) prints the resolved config
with the file, ``override`` or ``default`` that set each key.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
import os
import tempfile
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TypeVar

import yaml

from amplify_wm.errors import UserError

T = TypeVar("T")

CONFIG_FORMAT_VERSION = 1


class ConfigError(UserError, ValueError):
    """A config key or value that cannot be accepted; the message names the key."""


# --------------------------------------------------------------------------------------------
# Type checking of one value against a field's annotation.
# --------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Return ``value`` checked (and losslessly converted: int -> float, list -> tuple) to ``tp``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(value, tp, args, key)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"config key '{key}': {value!r} is not one of {list(args)}")
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"config key '{key}': expected a mapping for {tp.__name__}, got {value!r}")
        return build_config(tp, value, prefix=key + ".")
    if origin in (list, tuple):
        return _coerce_sequence(value, origin, args, key)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"config key '{key}': expected a mapping, got {value!r}")
        return dict(value)
    if tp in _SCALARS:
        return _coerce_scalar(value, tp, key)
    if isinstance(tp, type) and isinstance(value, tp):
        return value
    raise ConfigError(f"config key '{key}': {value!r} is not a {_type_name(tp)}")


def _coerce_union(value: Any, tp: Any, args: tuple, key: str) -> Any:
    if value is None and type(None) in args:
        return None
    options = [arg for arg in args if arg is not type(None)]
    if len(options) == 1:  # Optional[X]: X's own message (e.g. its __post_init__'s) says more
        return _coerce(value, options[0], key)
    for arg in options:
        try:
            return _coerce(value, arg, key)
        except ConfigError:
            pass
    raise ConfigError(f"config key '{key}': {value!r} is not a {_type_name(tp)}")


def _coerce_sequence(value: Any, origin: type, args: tuple, key: str) -> list | tuple:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"config key '{key}': expected a list, got {value!r}")
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise ConfigError(f"config key '{key}': expected {len(args)} values, got {value!r}")
        return tuple(_coerce(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    item_tp = args[0] if args else Any
    items = [_coerce(v, item_tp, f"{key}[{i}]") for i, v in enumerate(value)]
    return tuple(items) if origin is tuple else items


# Scalar types: the types a value may have (bool is no int, nor a float), what each is called in errors.
_SCALARS = {
    bool: ((bool,), "true/false"),
    int: ((int,), "an integer"),
    float: ((int, float), "a number"),
    str: ((str,), "a string"),
}


def _coerce_scalar(value: Any, tp: type, key: str) -> Any:
    accepted, name = _SCALARS[tp]
    if not isinstance(value, accepted) or (tp is not bool and isinstance(value, bool)):
        raise ConfigError(f"config key '{key}': expected {name}, got {value!r}")
    return float(value) if tp is float else value


def _unknown_key(key: str, known: list[str]) -> ConfigError:
    close = difflib.get_close_matches(key.rsplit(".", 1)[-1], known, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return ConfigError(f"unknown config key '{key}'{hint}; known keys here: {', '.join(sorted(known))}")


def require_positive(cfg_obj, *names: str) -> None:
    """Each named field of ``cfg_obj`` (a size or a count) must be >= 1."""
    for name in names:
        if getattr(cfg_obj, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg_obj, name)}")


def derive_field(cfg_obj, field: str, value, where: str):
    """Set a field derived from the data, a tokenizer or a text encoder; a hand-set value that
    disagrees (not the field's default) is an error, not silently replaced."""
    default = getattr(type(cfg_obj)(), field)
    current = getattr(cfg_obj, field)
    if current != value and current != default:
        raise ConfigError(f"{where}.{field} is {current!r}, but the data / tokenizer / text encoder give {value!r}")
    return dataclasses.replace(cfg_obj, **{field: value})


def build_config(cls: type[T], values: dict[str, Any], prefix: str = "") -> T:
    """Instantiate dataclass ``cls`` from a mapping, strictly."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in values.items():
        if key not in fields:
            raise _unknown_key(prefix + str(key), list(fields))
        kwargs[key] = _coerce(value, hints[key], prefix + key)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as err:  # __post_init__ validation
        raise ConfigError(f"config '{prefix.rstrip('.') or cls.__name__}': {err}") from err


# --------------------------------------------------------------------------------------------
# Public API.
# --------------------------------------------------------------------------------------------


def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain (YAML-safe) dict of a config dataclass; tuples become lists."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(cfg)


def _field_defaults(cls: type) -> dict[str, Any]:
    """The declared defaults of a config class as a plain tree, without running its
    ``__post_init__`` (which may resolve a null default from other fields, e.g. LIBERO's episodes
    per task from its suite: frozen here, it would ignore the suite the user then sets)."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = to_dict(f.default) if dataclasses.is_dataclass(f.default) else f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = to_dict(f.default_factory())
    return out


def _unwrap(tp: Any) -> Any:
    """Optional[X] -> X (the first non-None member of a union)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        dc = [a for a in inner if dataclasses.is_dataclass(a)]
        return dc[0] if dc else (inner[0] if len(inner) == 1 else tp)
    return tp


def _free_mapping(tp: Any) -> bool:
    """A ``dict[...]`` field (not a config class): its keys are free, set and replaced as a whole."""
    tp = _unwrap(tp)
    return tp is dict or typing.get_origin(tp) is dict or tp is Any


def _set_dotted(tree: dict[str, Any], dotted: str, value: Any, cls: type | None = None) -> None:
    """Set ``a.b.c`` in ``tree``; inside a free mapping field of ``cls`` (``dict[str, Any]``) missing
    keys are created, elsewhere an unknown key is an error."""
    parts = dotted.split(".")
    node, tp, free = tree, cls, False
    for part in parts[:-1]:
        if not free and tp is not None and dataclasses.is_dataclass(tp):
            tp = _unwrap(typing.get_type_hints(tp).get(part, Any))
            free = _free_mapping(tp)
        child = node.get(part)
        if child is None and free:
            child = node[part] = {}
        elif child is None and part in node and dataclasses.is_dataclass(tp):  # a null config section: its defaults
            child = node[part] = _field_defaults(tp)
        if not isinstance(child, dict):
            raise _unknown_key(dotted, list(node))
        node = child
    if parts[-1] not in node and not free:
        raise _unknown_key(dotted, list(node))
    node[parts[-1]] = value


def _field_type(cls: type, dotted: str) -> Any:
    tp: Any = cls
    for part in dotted.split("."):
        if _free_mapping(tp) and tp is not cls:
            return Any  # a key inside a free mapping: its value is read as YAML
        hints = typing.get_type_hints(tp) if dataclasses.is_dataclass(tp) else {}
        if part not in hints:
            raise _unknown_key(dotted, list(hints))
        tp = hints[part]
        # Optional[Dataclass] -> Dataclass (Optional[str] stays: "null" must parse as None)
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            inner = [a for a in typing.get_args(tp) if dataclasses.is_dataclass(a)]
            tp = inner[0] if inner else tp
    return tp


def _parse_value(raw: str, tp: Any) -> Any:
    """Command-line text -> value. YAML syntax (numbers, lists, null); plain text for str fields."""
    if tp is str:
        return raw
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        return raw
    if value is None and raw.strip() not in ("null", "~", "None", "none", ""):
        return raw
    return value


def parse_overrides(cls: type, args: list[str]) -> dict[str, Any]:
    """``["--a.b", "3", "--c=x", "--flag"]`` -> ``{"a.b": 3, "c": "x", "flag": True}``.

    Dashes in names map to underscores. A bare ``--flag`` sets a bool field to true.
    """
    out: dict[str, Any] = {}
    i = 0
    while i < len(args):
        arg = args[i]
        if not arg.startswith("--"):
            raise ConfigError(f"unexpected argument {arg!r}: overrides look like --key value")
        name = arg[2:]
        raw: str | None = None
        if "=" in name:
            name, raw = name.split("=", 1)
        name = name.replace("-", "_")
        tp = _field_type(cls, name)
        if raw is None:
            if tp is bool and (i + 1 >= len(args) or args[i + 1].startswith("--")):
                out[name] = True
                i += 1
                continue
            if i + 1 >= len(args):
                raise ConfigError(f"config key '{name}': missing value")
            raw = args[i + 1]
            i += 1
        out[name] = _parse_value(raw, tp)
        i += 1
    return out


def load_config(
    cls: type[T],
    path: str | os.PathLike | None = None,
    overrides: list[str] | dict[str, Any] | None = None,
) -> T:
    """Defaults of ``cls`` <- YAML preset at ``path`` (after its bases) <- dotted ``overrides``; strictly checked."""
    return load_config_with_sources(cls, path, overrides)[0]


def load_config_with_sources(
    cls: type[T],
    path: str | os.PathLike | None = None,
    overrides: list[str] | dict[str, Any] | None = None,
) -> tuple[T, dict[tuple[str, ...], str]]:
    """``load_config``, and which level set each key: key path -> the preset file or ``override``
    (a key no level set is the default; a path set as a whole stands for every key under it)."""
    tree = to_dict(cls())
    sources: dict[tuple[str, ...], str] = {}
    if path is not None:
        chain = read_preset_chain(path)
        for i, (where, level) in enumerate(chain):  # each level checked on its own, so an error names its file
            try:
                _merge(to_dict(cls()), level, prefix="", cls=cls)
            except ConfigError as err:
                if i == len(chain) - 1:
                    raise
                raise ConfigError(
                    f"config file {chain[-1][0]}: its base {where} does not fit {cls.__name__} "
                    f"(a preset of another command?): {err}"
                ) from err
        merged, sources = merge_preset_chain(chain)
        _merge(tree, merged, prefix="", cls=cls)
    if overrides:
        if isinstance(overrides, list):
            overrides = parse_overrides(cls, overrides)
        for key, value in overrides.items():
            _set_dotted(tree, key, value, cls)
            _set_source(sources, tuple(key.split(".")), OVERRIDE)
    return build_config(cls, tree), sources


# --------------------------------------------------------------------------------------------
# Presets that inherit: ``base:`` names a preset, relative to the file that names it.
# --------------------------------------------------------------------------------------------

BASE_KEY = "base"
OVERRIDE = "override"  # the source of a command-line (or caller's) override


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        loaded = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {path} is not valid YAML: {err}") from err
    if not isinstance(loaded, dict):
        raise ConfigError(f"config file {path} must hold a mapping, got {type(loaded).__name__}")
    loaded.pop("config_format_version", None)
    return loaded


def read_preset_chain(path: str | os.PathLike) -> list[tuple[str, dict[str, Any]]]:
    """A preset and its bases, the root base first: ``[(file, its mapping without base), ...]``.
    A missing file, a base that is not a path, or a cycle of bases is an error naming the files."""
    chain: list[tuple[str, dict[str, Any]]] = []
    seen: list[Path] = []
    current = Path(path)
    while True:
        if not current.is_file():
            if not chain:
                raise ConfigError(f"config file not found: {current}")
            raise ConfigError(
                f"config file {chain[-1][0]}: its base {current} is not found (a base is "
                "relative to the file that names it)"
            )
        if current.resolve() in seen:
            names = " -> ".join([str(f) for f, _ in chain] + [str(current)])
            raise ConfigError(f"config file {chain[0][0]}: its bases form a cycle: {names}")
        seen.append(current.resolve())
        level = _read_yaml(current)
        base = level.pop(BASE_KEY, None)
        chain.append((str(current), level))
        if base is None:
            return chain[::-1]
        if not isinstance(base, str) or not base.endswith((".yaml", ".yml")):
            raise ConfigError(f"config file {current}: base must name one YAML preset, got {base!r}")
        current = Path(os.path.normpath(current.parent / base))


def merge_preset_chain(chain: list[tuple[str, dict[str, Any]]]) -> tuple[dict[str, Any], dict[tuple[str, ...], str]]:
    """The levels of ``read_preset_chain`` merged, each over the one before: mappings key by key at
    every depth, lists and scalars replaced whole. Returns the tree and which file set each key."""
    tree: dict[str, Any] = {}
    sources: dict[tuple[str, ...], str] = {}

    def merge(node: dict[str, Any], new: dict[str, Any], where: str, path: tuple[str, ...]) -> None:
        for key, value in new.items():
            at = path + (key,)
            if isinstance(value, dict) and isinstance(node.get(key), dict):
                merge(node[key], value, where, at)
            else:
                node[key] = copy.deepcopy(value)
                _set_source(sources, at, where)  # replaces what the levels before set there
                if isinstance(value, dict) and value:  # a mapping: this file set the keys it lists, no others
                    del sources[at]
                    sources.update((leaf, where) for leaf in _leaf_paths(value, at))

    for where, level in chain:
        merge(tree, level, where, ())
    return tree, sources


def _leaf_paths(value: Any, path: tuple[str, ...]) -> Iterator[tuple[str, ...]]:
    """The key paths of a mapping's values that are not themselves non-empty mappings."""
    for key, sub in value.items():
        if isinstance(sub, dict) and sub:
            yield from _leaf_paths(sub, path + (key,))
        else:
            yield path + (key,)


def _set_source(sources: dict[tuple[str, ...], str], path: tuple[str, ...], where: str) -> None:
    """``path`` set as a whole by ``where``: what earlier levels set under it is gone."""
    for key in [k for k in sources if k[: len(path)] == path]:
        del sources[key]
    sources[path] = where


def source_of(sources: dict[tuple[str, ...], str], path: tuple[str, ...]) -> str:
    """The level that set ``path``: its own entry or the nearest enclosing one; else the default."""
    for n in range(len(path), 0, -1):
        if path[:n] in sources:
            return sources[path[:n]]
    return "default"


def show_config(
    cls: type, path: str | os.PathLike | None = None, overrides: list[str] | dict[str, Any] | None = None
) -> str:
    """The resolved config as YAML (it loads back to the same config), each key commented with the
    preset file, ``override`` or ``default`` that set it."""
    cfg, sources = load_config_with_sources(cls, path, overrides)
    chain = " <- ".join(f for f, _ in read_preset_chain(path)[::-1]) if path is not None else "defaults"
    lines: list[tuple[str, str]] = []

    def flow(value: Any) -> str:
        return yaml.safe_dump([value], default_flow_style=True, width=float("inf"), sort_keys=False).strip()[1:-1]

    def walk(node: dict[str, Any], path: tuple[str, ...], indent: str) -> None:
        for key, value in node.items():
            at, head = path + (key,), f"{indent}{flow(key)}:"
            if isinstance(value, dict) and value:
                lines.append((head, source_of(sources, at) if at in sources else ""))
                walk(value, at, indent + "  ")
            elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
                lines.append((head, source_of(sources, at)))
                lines.extend((f"{indent}  - {flow(v)}", "") for v in value)
            else:
                lines.append((f"{head} {flow(value)}", source_of(sources, at)))

    walk(to_dict(cfg), (), "")
    width = min(max(len(text) for text, _ in lines), 70)
    body = [f"{text.ljust(width)}  # {src}" if src else text for text, src in lines]
    return "\n".join([f"# {cls.__name__} resolved from {chain}", *body]) + "\n"


def _merge(base: dict[str, Any], new: dict[str, Any], prefix: str, cls: type | None = None) -> None:
    """Merge a YAML mapping into the defaults' tree: config classes key by key (an unknown key is
    an error), a free mapping field (``dict[str, Any]``) replaced as a whole."""
    hints = typing.get_type_hints(cls) if cls is not None and dataclasses.is_dataclass(cls) else {}
    for key, value in new.items():
        if key not in base:
            raise _unknown_key(prefix + str(key), list(base))
        tp = _unwrap(hints[key]) if key in hints else None
        if base[key] is None and isinstance(value, dict) and dataclasses.is_dataclass(tp):
            base[key] = _field_defaults(tp)  # a null config section: the YAML's keys over its defaults
        if isinstance(base[key], dict) and isinstance(value, dict) and not (tp is not None and _free_mapping(tp)):
            _merge(base[key], value, prefix + key + ".", tp if dataclasses.is_dataclass(tp) else None)
        else:
            base[key] = value


def save_config(cfg: Any, path: str | os.PathLike) -> Path:
    """Write the fully resolved config as YAML, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"config_format_version": CONFIG_FORMAT_VERSION, **to_dict(cfg)}
    text = f"# resolved {type(cfg).__name__}\n" + yaml.safe_dump(data, sort_keys=False)
    atomic_write_text(path, text)
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary file next to ``path`` to write; moved onto ``path`` (mode 0644) only when the
    block ends without error, so a killed run never leaves a half-written file under that name."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
