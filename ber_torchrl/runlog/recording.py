"""Read a saved Rerun recording back (what tests and reports need of ``run.rrd`` and its
segments)."""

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


def recorded_epochs(path: str | Path, entity: str) -> list[int]:
    """The ``epoch`` times of ``entity``'s rows (e.g. ``/train/success``) in an ``.rrd`` file,
    in order."""
    store = rr.chunk.RrdReader(str(path)).store()
    epochs = [
        epoch
        for chunk in store.stream().to_chunks()
        if chunk.entity_path == entity
        for epoch in chunk.to_record_batch().column("epoch").to_pylist()
    ]
    return sorted(epochs)
