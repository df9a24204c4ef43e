"""Typed parameter structures."""

from __future__ import annotations

from dataclasses import FrozenInstanceError, dataclass
from pathlib import Path
from typing import Literal

import pytest

from vcc_pipeline import param
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.params import describe_params, parse_params


@dataclass(frozen=True)
class P:
    k: int = param(5, "count", ge=1)
    x: float = param(0.5, "ratio", gt=0, lt=1)
    mode: Literal["a", "b"] = param("a", "mode")
    flag: bool = param(False, "flag")
    where: Path | None = param(None, "a file")
    lows: tuple[float, ...] = param((0.0, 1.0), "bounds")
    need: str = param(help="required")


def parse(table, **kw):
    return parse_params(P, table, file="f.toml", section="s", base_dir=Path("/base"), **kw)


def test_defaults_and_coercion():
    p = parse({"need": "y", "x": 0.25, "lows": [1, 2], "where": "rel/x.txt"})
    assert p.k == 5 and p.x == 0.25 and p.lows == (1.0, 2.0)
    assert p.where == Path("/base/rel/x.txt")
    with pytest.raises(FrozenInstanceError):
        p.k = 3


def test_int_accepted_for_float_but_not_bool_for_int():
    assert parse({"need": "y", "x": 0.5}).x == 0.5
    with pytest.raises(ConfigError, match="integer"):
        parse({"need": "y", "k": True})


@pytest.mark.parametrize(
    "table, key, needle",
    [
        ({"need": "y", "k": 0}, "s.k", "1 <= value"),
        ({"need": "y", "x": 1.0}, "s.x", "0 < value < 1"),
        ({"need": "y", "mode": "c"}, "s.mode", "'a', 'b'"),
        ({"need": "y", "flag": "yes"}, "s.flag", "true, false"),
        ({"need": "y", "lows": 3}, "s.lows", "array"),
        ({"need": "y", "bogus": 1}, "s.bogus", "flag"),
        ({}, "s.need", "required"),
    ],
)
def test_errors_name_key_and_allowed(table, key, needle):
    with pytest.raises(ConfigError) as info:
        parse(table)
    assert info.value.key == key
    assert needle in str(info.value)
    assert "f.toml" in str(info.value)


def test_describe():
    rows = {r.name: r for r in describe_params(P)}
    assert rows["k"].default == 5 and rows["k"].bounds == "1 <= value"
    assert rows["need"].required
    assert rows["mode"].type == "'a' | 'b'"
    assert rows["where"].type == "path | none"
