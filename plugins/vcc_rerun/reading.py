"""Reading recordings back (tests, scripts, the pictures in the docs).

A thin layer over :class:`rerun.chunk.RrdReader`: the rows of each entity as plain
Python values, keyed by column name (timelines and components, e.g. ``"iteration"``,
``"wall_time"``, ``"Scalars:scalars"``), sorted by the ``iteration`` timeline when the
entity has one. The writer must have been disconnected (the run ended) first.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from rerun.chunk import RrdReader

__all__ = ["Recording", "read_recording", "recording_ids"]


class Recording:
    """The recordings' rows by entity path (``"metrics/coverage"``, no leading slash)."""

    def __init__(
        self, application_id: str, recording_id: str, rows: dict[str, list[dict]], blueprints: int
    ) -> None:
        self.application_id = application_id
        self.recording_id = recording_id
        self.rows = rows
        self.num_blueprints = blueprints

    @property
    def entities(self) -> list[str]:
        return sorted(self.rows)

    def column(self, entity: str, column: str) -> list:
        """The values of one column of ``entity``, in row order (None where absent)."""
        return [r.get(column) for r in self.rows.get(entity, [])]

    def scalars(self, entity: str, timeline: str = "iteration") -> tuple[list, list[float]]:
        """(times, values) of a ``Scalars`` entity, ordered by ``timeline``."""
        rows = [r for r in self.rows.get(entity, []) if r.get("Scalars:scalars") is not None]
        rows.sort(key=lambda r: (r.get(timeline) is None, r.get(timeline)))
        return [r.get(timeline) for r in rows], [float(r["Scalars:scalars"][0]) for r in rows]


def _order(row: dict):
    it = row.get("iteration")
    wall = row.get("wall_time")
    return (it is None, it or 0, wall is None, wall.total_seconds() if wall is not None else 0.0)


def recording_ids(path: str | Path) -> list[tuple[str, str]]:
    """(application id, recording id) of every recording in an .rrd file."""
    return [(s.application_id, s.recording_id) for s in RrdReader(path).recordings()]


def read_recording(path: str | Path, index: int = 0) -> Recording:
    """Every row of the ``index``-th recording in the file."""
    reader = RrdReader(path)
    stores = reader.recordings()
    store = stores[index]
    rows: dict[str, list[dict]] = defaultdict(list)
    for chunk in reader.stream(store=store).to_chunks():
        entity = chunk.entity_path.lstrip("/")
        data = chunk.to_record_batch().to_pydict()
        names = [k for k in data if k != "rerun.controls.RowId"]
        for i in range(chunk.num_rows):
            rows[entity].append({k: data[k][i] for k in names})
    for items in rows.values():
        if any("iteration" in r for r in items):
            items.sort(key=_order)
    return Recording(store.application_id, store.recording_id, dict(rows), len(reader.blueprints()))
