"""Configurations a user needs covered (IK solutions, demonstrations, a home pose).

A seeds file is CSV (one configuration per row, comma-separated; lines starting with
``#`` and a first line of column names are skipped), ``.npy`` (an (N, n) array, or (n,)
for one configuration) or YAML (a list of configurations, or a mapping from names to
configurations). Every configuration must have the scene's dimension, be finite and
lie within the configuration limits; the first one that does not is one input error
naming the file and the row.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import yaml

from vcc_pipeline import InputError

__all__ = ["read_seeds", "check_seeds", "SUFFIXES"]

SUFFIXES = (".csv", ".npy", ".yaml", ".yml")


def read_seeds(path: Path) -> tuple[list[str], list[list]]:
    """(names, rows) of the configurations in ``path``; rows are lists of raw values."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(
            f"{path}: a seeds file must end in {', '.join(SUFFIXES)} "
            f"(sampler.seeds_file), not {path.suffix or 'no suffix'!r}"
        )
    if not path.is_file():
        raise InputError(f"{path}: seeds file not found (sampler.seeds_file)")
    try:
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
            rows = [list(np.atleast_1d(arr))] if arr.ndim == 1 else [list(r) for r in arr]
            if arr.ndim not in (1, 2):
                raise InputError(
                    f"{path}: an array of shape {arr.shape}; expected (N, n) "
                    "configurations (sampler.seeds_file)"
                )
            names = [f"row {i + 1}" for i in range(len(rows))]
        elif suffix == ".csv":
            names, rows = _read_csv(path)
        else:
            names, rows = _read_yaml(path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            f"{path}: not a readable seeds file ({type(exc).__name__}: {exc}) (sampler.seeds_file)"
        ) from None
    if not rows:
        raise InputError(f"{path}: the seeds file holds no configuration (sampler.seeds_file)")
    return names, rows


def _read_csv(path: Path) -> tuple[list[str], list[list]]:
    names, rows = [], []
    with path.open(newline="", encoding="utf-8") as fh:
        lines = [
            (i + 1, r)
            for i, r in enumerate(csv.reader(fh))
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
        ]
    for k, (line, row) in enumerate(lines):
        if k == 0 and not _numeric(row):
            continue  # a header of column names
        names.append(f"row {len(rows) + 1} (line {line})")
        rows.append([c.strip() for c in row])
    return names, rows


def _numeric(row: list[str]) -> bool:
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True


def _read_yaml(path: Path) -> tuple[list[str], list[list]]:
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if isinstance(data, dict):
        return [str(k) for k in data], [_as_list(v) for v in data.values()]
    if isinstance(data, list):
        return [f"row {i + 1}" for i in range(len(data))], [_as_list(v) for v in data]
    raise InputError(
        f"{path}: expected a list of configurations or a mapping from names to "
        f"configurations, got {type(data).__name__} (sampler.seeds_file)"
    )


def _as_list(value) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value]


def check_seeds(
    path: Path, names: list[str], rows: list[list], lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """The (N, n) float array of ``rows``; the first bad row is an InputError naming
    ``path`` and the row (wrong dimension, not a number, NaN/inf, outside the limits)."""
    n = lower.shape[0]
    out = np.empty((len(rows), n))
    for i, (name, row) in enumerate(zip(names, rows)):
        where = f"{path}: {name}"
        if len(row) != n:
            raise InputError(
                f"{where}: {len(row)} values, but the scene has {n} dimensions (sampler.seeds_file)"
            )
        try:
            q = np.array([float(v) for v in row])
        except (TypeError, ValueError):
            raise InputError(f"{where}: {row!r} is not a list of {n} numbers (sampler.seeds_file)") from None
        if not np.all(np.isfinite(q)):
            raise InputError(f"{where}: {q.tolist()} is not finite (NaN or inf) (sampler.seeds_file)")
        bad = np.flatnonzero((q < lower) | (q > upper))
        if bad.size:
            j = int(bad[0])
            raise InputError(
                f"{where}: coordinate {j} = {float(q[j])!r} is outside the configuration "
                f"limits [{float(lower[j])!r}, {float(upper[j])!r}] (sampler.seeds_file)"
            )
        out[i] = q
    return out
