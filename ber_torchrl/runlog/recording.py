"""Read a saved Rerun recording back (what tests and reports need of ``run.rrd``)."""

from __future__ import annotations

from pathlib import Path

import rerun as rr


def recorded_entities(path: str | Path) -> set[str]:
    """The entity paths logged in the first recording of an ``.rrd`` file."""
    schema = rr.chunk.RrdReader(str(path)).store().schema()
    return {entity for entity in schema.entity_paths() if not entity.startswith("/__")}


def recording_id(path: str | Path) -> str:
    """The recording id of the first recording in an ``.rrd`` file."""
    return rr.chunk.RrdReader(str(path)).recordings()[0].recording_id
