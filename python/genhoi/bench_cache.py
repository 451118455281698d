"""The bench's per-job cache (``<out>/cache/<job>-<fingerprint>.json``), which cannot lie.

A cache entry is keyed by everything that defines its job — the :class:`~genhoi.bench.Job`
fields (table, object, distance, evaluation distances, azimuth, seed, trials, methods, image
size, root path, controller, re-solve), the bench's fixed settings (root-tracking noise of the
assisted controller, video duration, motion rate) and the genhoi
version — hashed into a fingerprint that is part of the file name *and* stored inside it. On
resume an entry is used only if it parses, has this schema version and fingerprint, and holds
exactly the records the job produces (one per method × evaluation distance × trial, each with
the fields and types of :class:`~genhoi.bench.TrialRecord` and the job's own labels). Anything
else is reported (:class:`CacheProblem`) and the job is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

#: Version of the cache file layout; bump when a record's meaning changes.
CACHE_SCHEMA = 2


@dataclass(frozen=True)
class CacheProblem:
    """Why a cache file was not used (then its job is recomputed)."""

    path: Path
    reason: str

    def __str__(self) -> str:
        return f"cache {self.path.name}: {self.reason}; recomputing"


def job_identity(job, settings: dict[str, Any]) -> dict[str, Any]:
    """Everything that defines ``job``'s records: its fields, the bench ``settings`` and the version."""
    from . import __version__

    return {"job": _plain(asdict(job)), "settings": _plain(settings), "genhoi_version": __version__,
            "schema": CACHE_SCHEMA}  # fmt: skip


def fingerprint(identity: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of ``identity``."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def cache_path(cache_dir: Path, job, identity: dict[str, Any]) -> Path:
    """``<cache_dir>/<job.key>-<first 16 hex digits of the fingerprint>.json``."""
    return Path(cache_dir) / f"{job.key}-{fingerprint(identity)[:16]}.json"


def expected_record_count(job) -> int:
    """Records a job writes: methods × evaluation distances (one for Table II / azimuth) × trials."""
    poses = len(job.eval_distances) if job.table == "table4" else 1
    return len(job.methods) * poses * job.trials


def write_entry(path: Path, identity: dict[str, Any], records: list[dict]) -> None:
    """Writes a cache entry atomically."""
    from .trajectory import atomic_write

    entry = {"schema": CACHE_SCHEMA, "fingerprint": fingerprint(identity), "identity": identity, "records": records}
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(entry)))


def read_entry(path: Path, job, identity: dict[str, Any]) -> list[dict] | CacheProblem | None:
    """The cached records of ``job``; ``None`` when there is no entry; a :class:`CacheProblem`
    when the entry is unreadable, of another job or settings, or its records are malformed."""
    if not path.exists():
        return None
    try:
        entry = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        return CacheProblem(path, f"unreadable ({type(error).__name__})")
    if not isinstance(entry, dict):
        return CacheProblem(path, f"expected an object, got {type(entry).__name__}")
    if entry.get("schema") != CACHE_SCHEMA:
        return CacheProblem(path, f"schema {entry.get('schema')!r}, expected {CACHE_SCHEMA}")
    if entry.get("fingerprint") != fingerprint(identity) or entry.get("identity") != identity:
        return CacheProblem(path, "written for other job settings")
    records = entry.get("records")
    if not isinstance(records, list):
        return CacheProblem(path, "no record list")
    expected = expected_record_count(job)
    if len(records) != expected:
        return CacheProblem(path, f"{len(records)} records, expected {expected}")
    for index, record in enumerate(records):
        problem = record_problem(record, job)
        if problem:
            return CacheProblem(path, f"record {index}: {problem}")
    return records


def record_problem(record: Any, job) -> str | None:
    """Why ``record`` is not a :class:`~genhoi.bench.TrialRecord` of ``job`` (``None`` if it is)."""
    from .bench import TrialRecord

    if not isinstance(record, dict):
        return f"expected an object, got {type(record).__name__}"
    names = [f.name for f in fields(TrialRecord)]
    missing = [name for name in names if name not in record]
    if missing:
        return f"missing {missing}"
    extra = sorted(set(record) - set(names))
    if extra:
        return f"unknown fields {extra}"
    checks = {
        "table": lambda v: v == job.table,
        "object": lambda v: v == job.object_name,
        "method": lambda v: v in job.methods,
        "trial": lambda v: _is_int(v) and 0 <= v < job.trials,
        "seed": _is_int,
        "success": lambda v: isinstance(v, bool),
        "fell": lambda v: isinstance(v, bool),
        "distance": _is_finite,
        "azimuth": _is_finite,
        "video_distance": _is_finite,
        "lift_duration_s": lambda v: _is_finite(v) and v >= 0,
        "hand_contact_error_m": lambda v: v is None or (_is_finite(v) and v >= 0),
        "root_error_mean_m": lambda v: v is None or (_is_finite(v) and v >= 0),
        "timings_s": lambda v: isinstance(v, dict),
        "error": lambda v: v is None or isinstance(v, str),
        "controller": lambda v: v == job.controller,
    }
    for name, check in checks.items():
        if not check(record[name]):
            return f"bad {name}={record[name]!r}"[:200]
    return None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _plain(value: Any) -> Any:
    """JSON-shaped copy (tuples → lists) so that an identity compares equal to its parsed JSON."""
    return json.loads(json.dumps(value, default=lambda member: member.value))  # enums by value


__all__ = [
    "CACHE_SCHEMA",
    "CacheProblem",
    "cache_path",
    "expected_record_count",
    "fingerprint",
    "job_identity",
    "read_entry",
    "record_problem",
    "write_entry",
]  # fmt: skip
