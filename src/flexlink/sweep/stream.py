"""Rows on disk as batches finish, so that a sweep stopped at 90 % keeps its 90 %.

While a sweep runs, each finished batch becomes one Parquet file in DIR/samples.parts/ (written
under a temporary name and renamed, so a file there is always whole; `pandas.read_parquet`
reads the folder). Each file carries the sweep's key, a hash of everything that decides its
rows (the FMU's bytes, the plan and the sample table), and each row its run number. `--resume`
reads the folder back, keeps the rows of the same key and runs only the runs that are missing;
a folder of another sweep is refused. When the sweep completes, the rows become
DIR/samples.parquet and the folder is removed.
"""
from __future__ import annotations

import hashlib
import os
import shutil
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..inputs.errors import InputError
from .rows import Rows, metric_columns

PARTS = "samples.parts"
KEY = b"flexlink.sweep_key"


def sweep_key(plan, samples: np.ndarray) -> str:
    """A hash of what decides the rows; the runner's bytes and the kept runs do not."""
    digest = hashlib.sha256(plan.digest.encode())
    for item in fields(plan):
        if item.name not in ("fmu_bytes", "runner", "kept_runs", "reference"):
            digest.update(repr(getattr(plan, item.name)).encode())
    for name, (t, y) in sorted((plan.reference or {}).items()):
        digest.update(name.encode() + np.ascontiguousarray(t).tobytes() + np.ascontiguousarray(y).tobytes())
    digest.update(np.ascontiguousarray(samples, dtype=float).tobytes())
    return digest.hexdigest()


class PartsWriter:
    """Writes each Rows it is given as one file of DIR/samples.parts/."""

    def __init__(self, out: Path, plan, key: str):
        self.folder = Path(out) / PARTS
        self.folder.mkdir(parents=True, exist_ok=True)
        self.columns, self.key = metric_columns(plan), key
        self.count = len(list(self.folder.glob("part-*.parquet")))

    def __call__(self, rows: Rows) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq
        trajectories = [np.ascontiguousarray(rows.trajectories[r], dtype=float).tobytes()
                        if r in rows.trajectories else None for r in rows.run.tolist()]
        table = pa.table({"run": rows.run, "status": rows.status, "error": rows.error,
                          "stopped_at": rows.stopped_at,
                          **{c: rows.metrics[:, j] for j, c in enumerate(self.columns)},
                          "trajectory": pa.array(trajectories, type=pa.binary())},
                         metadata={KEY: self.key.encode()})
        path = self.folder / f"part-{self.count:06d}.parquet"
        self.count += 1
        # a leading dot: Parquet readers skip the file, so a sweep killed mid-write leaves a
        # folder that pandas.read_parquet still reads whole
        temporary = path.with_name(f".{path.name}.tmp")
        # parts are read back once (or by --resume): no dictionary pages or statistics to
        # make, and no compression (Snappy shrinks the trajectories' floats by nothing, for
        # 0.4 s of this process's CPU in a 2000-run AMM sweep, taken from the workers)
        pq.write_table(table, temporary, use_dictionary=False, write_statistics=False, compression="none")
        os.replace(temporary, path)


def remove_parts(out: Path) -> None:
    shutil.rmtree(Path(out) / PARTS, ignore_errors=True)


def read_parts(out: Path, plan, key: str) -> list[Rows]:
    """The rows a stopped sweep of the same key left in DIR/samples.parts/ (none if no folder)."""
    import pyarrow.parquet as pq
    folder = Path(out) / PARTS
    columns = metric_columns(plan)
    parts = []
    for path in sorted(folder.glob("part-*.parquet")):
        table = pq.read_table(path)
        found = (table.schema.metadata or {}).get(KEY, b"").decode()
        if found != key:
            raise InputError("--resume", f"{folder} holds the rows of another sweep (key {found[:12]}, this "
                             f"one {key[:12]}): give a new --out, or run without --resume to start again")
        data = table.to_pydict()
        parts.append(Rows(np.array(data["run"], dtype=np.int64), data["status"], data["error"],
                          np.array(data["stopped_at"], dtype=float),
                          np.column_stack([np.array(data[c], dtype=float) for c in columns])
                          if columns else np.empty((len(data["run"]), 0)),
                          {run: _trajectory(plan, blob, path) for run, blob in zip(data["run"], data["trajectory"])
                           if blob is not None}))
    return parts


def _trajectory(plan, blob: bytes, path: Path) -> np.ndarray:
    shape = (len(range(0, plan.steps + 1, plan.trajectory_every)), len(plan.output_names))
    if len(blob) != 8 * shape[0] * shape[1]:
        raise InputError("--resume", f"{path} holds a trajectory of {len(blob)} bytes, not the "
                         f"{8 * shape[0] * shape[1]} of {shape[0]} points x {shape[1]} outputs")
    return np.frombuffer(blob, dtype=float).reshape(shape).copy()


def without_done(samples: list, parts: list[Rows]) -> list:
    done = set(np.concatenate([p.run for p in parts]).tolist()) if parts else set()
    return [sample for sample in samples if sample[0] not in done]
