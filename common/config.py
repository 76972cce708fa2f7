"""Typed configuration: dataclasses filled from TOML tables and ``key=value`` CLI overrides.

Every component owns a frozen dataclass config with the papers' defaults and validates its own
ranges in ``__post_init__``; this module only maps plain data onto those dataclasses, naming the
file and the field in every error.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from common.errors import ConfigError

T = TypeVar("T")


def load_toml(path: str | Path) -> dict:
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def _coerce(value: Any, tp: Any, where: str, base: Any = None) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: bad value {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {value!r}")
        return from_dict(tp, value, where, base)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected an array, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(
            _coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: unsupported field type {tp!r}")


def _default_of(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def from_dict(cls: type[T], data: dict, where: str = "", base: T | None = None) -> T:
    """Build dataclass ``cls`` from ``data`` on top of ``base`` (or the field defaults): a table
    names only what it changes. Unknown keys and bad values raise ConfigError."""
    hints = typing.get_type_hints(cls)
    by_name = {f.name: f for f in dataclasses.fields(cls) if f.init}
    fields = set(by_name)
    unknown = sorted(set(data) - fields)
    prefix = f"{where}." if where else ""
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key; valid keys of {where or cls.__name__}: "
            + ", ".join(sorted(fields))
        )
    kwargs = {}
    for key, value in data.items():
        nested = getattr(base, key) if base is not None else _default_of(by_name[key])
        kwargs[key] = _coerce(value, hints[key], f"{prefix}{key}", nested)
    try:
        return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"teleop.k_n_m=1500"`` → (["teleop", "k_n_m"], 1500); the value is read as TOML."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}: expected key=value, e.g. teleop.k_n_m=1500")
    key, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string
    return key.strip().split("."), value


def merge(base: dict, path: list[str], value: Any) -> dict:
    node = base
    for part in path[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"override {'.'.join(path)}: {part} is not a table")
    node[path[-1]] = value
    return base


def load_config(cls: type[T], path: str | Path | None, section: str, overrides=()) -> T:
    """Read table ``section`` of TOML file ``path`` (if any), apply overrides, build ``cls``."""
    data: dict = {}
    source = "defaults"
    if path is not None:
        source = str(path)
        full = load_toml(path)
        data = full.get(section, {})
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: [{section}] must be a table")
    for text in overrides:
        merge(data, *parse_override(text))
    try:
        return from_dict(cls, data, section)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
