"""Typed, frozen parameter structures for backends, validated at load time.

A backend declares its parameters as a frozen dataclass whose fields are made with
:func:`param`::

    @dataclass(frozen=True)
    class GreedyParams:
        min_clique_size: int = param(10, "s_min: smallest clique kept", ge=1)

Supported field types: ``bool``, ``int``, ``float``, ``str``, ``pathlib.Path``,
``typing.Literal[...]`` (choices), ``tuple[float, ...]`` / ``tuple[int, ...]``, and any of
these ``| None``. :func:`parse_params` turns a TOML table into an instance, or raises one
:class:`~vcc_pipeline.errors.ConfigError` naming the file, key, value and allowed values.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from .errors import ConfigError

__all__ = ["param", "parse_params", "describe_params", "ParamInfo", "NoParams", "did_you_mean"]


def did_you_mean(name: str, choices: typing.Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the choices closest to ``name`` (difflib), or ``""``."""
    close = difflib.get_close_matches(str(name), list(choices), n=3, cutoff=0.7)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def param(
    default: Any = MISSING,
    help: str = "",
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:
    """A documented dataclass field with optional numeric bounds.

    ``default=MISSING`` makes the parameter required (and keyword-only, so required
    and optional parameters may be declared in any order). Mutable defaults are not
    allowed; use tuples.
    """
    metadata = {"help": help, "ge": ge, "gt": gt, "le": le, "lt": lt}
    return dataclasses.field(default=default, metadata=metadata, kw_only=default is MISSING)


@dataclass(frozen=True)
class NoParams:
    """Parameter structure of a backend that takes none."""


@dataclass(frozen=True)
class ParamInfo:
    """One parameter as listed by ``vcc plugins``."""

    name: str
    type: str
    default: Any
    required: bool
    help: str
    bounds: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "type": self.type,
            "default": _jsonable(self.default),
            "required": self.required,
            "help": self.help,
            "bounds": self.bounds,
        }


def describe_params(cls: type) -> list[ParamInfo]:
    """The schema of a parameter dataclass, in declaration order."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        required = f.default is MISSING
        out.append(
            ParamInfo(
                name=f.name,
                type=_type_name(hints[f.name]),
                default=None if required else f.default,
                required=required,
                help=f.metadata.get("help", ""),
                bounds=_bounds_text(f.metadata),
            )
        )
    return out


def parse_params(
    cls: type,
    table: dict[str, Any],
    *,
    file: Path | str | None,
    section: str,
    base_dir: Path,
    cwd_keys: frozenset[str] = frozenset(),
    ignore: frozenset[str] = frozenset(),
) -> Any:
    """Validate ``table`` (one TOML section) against ``cls`` and build an instance.

    ``section`` prefixes key paths in errors. Relative ``Path`` values resolve against
    ``base_dir``, except keys listed in ``cwd_keys`` (set on the command line), which
    resolve against the current directory. Keys in ``ignore`` are skipped.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key in ignore:
            continue
        if key not in fields:
            allowed = sorted(fields) or ["(no parameters)"]
            # A backend names keys that its siblings offer and it does not, with the reason.
            unoffered = getattr(cls, "UNOFFERED", {})
            raise ConfigError(
                unoffered[key] if key in unoffered else "unknown key" + did_you_mean(key, fields),
                file=file,
                key=f"{section}.{key}",
                allowed=allowed,
            )
    values = {}
    for name, f in fields.items():
        path = f"{section}.{name}"
        if name not in table:
            if f.default is MISSING:
                raise ConfigError("required key is missing", file=file, key=path)
            continue
        base = Path.cwd() if path in cwd_keys else base_dir
        value = _coerce(hints[name], table[name], file=file, key=path, base_dir=base)
        _check_bounds(value, f.metadata, file=file, key=path)
        values[name] = value
    try:
        return cls(**values)
    except (ValueError, TypeError) as exc:  # the structure's own cross-field checks
        raise ConfigError(str(exc), file=file, key=section) from None


def _coerce(tp: Any, value: Any, *, file, key: str, base_dir: Path) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if value is None:
            return None
        if len(options) == 1:
            return _coerce(options[0], value, file=file, key=key, base_dir=base_dir)
        raise TypeError(f"unsupported parameter type {tp!r}")
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise ConfigError(
                "not one of the choices",
                file=file,
                key=key,
                value=value,
                allowed=[repr(c) for c in choices],
            )
        return value
    if origin is tuple:
        args = get_args(tp)
        item = args[0]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(
                "expected an array",
                file=file,
                key=key,
                value=value,
                allowed=f"an array of {_type_name(item)}",
            )
        return tuple(
            _coerce(item, v, file=file, key=f"{key}[{i}]", base_dir=base_dir) for i, v in enumerate(value)
        )
    return _coerce_scalar(tp, value, file=file, key=key, base_dir=base_dir)


def _coerce_scalar(tp: Any, value: Any, *, file, key: str, base_dir: Path) -> Any:
    """A bool, int, float, str or Path value checked against its declared type."""
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(
                "expected a boolean",
                file=file,
                key=key,
                value=value,
                allowed="true, false",
            )
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(
                "expected an integer",
                file=file,
                key=key,
                value=value,
                allowed="an integer",
            )
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError("expected a number", file=file, key=key, value=value, allowed="a number")
        if not math.isfinite(value):
            raise ConfigError(
                "expected a finite number",
                file=file,
                key=key,
                value=value,
                allowed="a finite number",
            )
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError("expected a string", file=file, key=key, value=value, allowed="a string")
        return value
    if tp is Path:
        if not isinstance(value, str) or not value:
            raise ConfigError(
                "expected a path string",
                file=file,
                key=key,
                value=value,
                allowed="a file path",
            )
        p = Path(value).expanduser()
        return p if p.is_absolute() else (base_dir / p).resolve()
    raise TypeError(f"unsupported parameter type {tp!r}")


def _check_bounds(value: Any, meta: Mapping, *, file, key: str) -> None:
    if value is None:
        return
    items = value if isinstance(value, tuple) else (value,)
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        ok = True
        if meta.get("ge") is not None and not v >= meta["ge"]:
            ok = False
        if meta.get("gt") is not None and not v > meta["gt"]:
            ok = False
        if meta.get("le") is not None and not v <= meta["le"]:
            ok = False
        if meta.get("lt") is not None and not v < meta["lt"]:
            ok = False
        if not ok:
            raise ConfigError(
                "out of range",
                file=file,
                key=key,
                value=value,
                allowed=_bounds_text(meta),
            )


def _bounds_text(meta: Mapping) -> str:
    lo = hi = ""
    if meta.get("ge") is not None:
        lo = f"{_num(meta['ge'])} <= "
    elif meta.get("gt") is not None:
        lo = f"{_num(meta['gt'])} < "
    if meta.get("le") is not None:
        hi = f" <= {_num(meta['le'])}"
    elif meta.get("lt") is not None:
        hi = f" < {_num(meta['lt'])}"
    return f"{lo}value{hi}" if (lo or hi) else ""


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in get_args(tp) if a is not type(None)]
        return " | ".join(_type_name(a) for a in inner) + " | none"
    if origin is Literal:
        return " | ".join(repr(c) for c in get_args(tp))
    if origin is tuple:
        return f"array of {_type_name(get_args(tp)[0])}"
    if tp is Path:
        return "path"
    return getattr(tp, "__name__", str(tp))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


def params_as_dict(instance: Any) -> dict[str, Any]:
    """A parameter instance as plain TOML/JSON values (paths as strings)."""
    return {f.name: _jsonable(getattr(instance, f.name)) for f in dataclasses.fields(instance)}
