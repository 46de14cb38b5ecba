"""The streaming side of a batch run: the append-only ledger ``records.jsonl`` (one line per
clip as it finishes) and the dataset summary, built from a bounded structure.

The summary keeps, per clip, only the two numbers its percentiles need (8 bytes each) and
a heap of the worst :data:`WORST` rows; every other figure is a running sum. So a run over
millions of clips holds a few tens of bytes per clip, never a record or an array.
"""

from __future__ import annotations

import csv
import heapq
import io
import json
import os
from array import array
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from keyposes.batch.records import ClipRecord, Failure, Record
from keyposes.io._atomic import atomic_write_text, fresh_append_file
from keyposes.result import BATCH_COLUMNS

__all__ = ["LEDGER", "WORST", "Ledger", "SummaryBuilder", "read_ledger", "summary_lines", "write_csv_from_ledger"]

LEDGER = "records.jsonl"
#: Rows of the worst clips kept for ``summary.json`` (worst first).
WORST = 20
PERCENTILES = (50, 90, 99, 100)


def _line(rec: Mapping[str, Any]) -> bytes:
    return (json.dumps(rec, allow_nan=False, separators=(",", ":")) + "\n").encode()


class Ledger:
    """``records.jsonl`` of one run: a new file when the run starts, then one line appended
    (one ``write`` of an ``O_APPEND`` descriptor, then fsync) per clip finished, failed or
    skipped. A kill can cut only the last line, which :func:`read_ledger` passes over.

    The new file replaces the old one by a rename (:func:`keyposes.io._atomic.fresh_append_file`):
    a symbolic link there is refused (``OutputError``) and a file it shared with another name
    is never truncated."""

    def __init__(self, path: Path):
        self.path = path
        self._fd = fresh_append_file(path)

    def append(self, rec: Record) -> None:
        os.write(self._fd, _line(rec.to_json()))
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_ledger(path: Path) -> Iterator[dict[str, Any]]:
    """The records of a ledger, one at a time (a cut last line is passed over)."""
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            try:
                yield json.loads(line)
            except ValueError:
                continue


def write_csv_from_ledger(ledger: Path, out: Path) -> Path:
    """``summary.csv``: one row (:data:`~keyposes.result.BATCH_COLUMNS`) per clip done, in the
    order they finished, streamed from the ledger."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(BATCH_COLUMNS)
    for rec in read_ledger(ledger):
        if rec.get("status") in ("ok", "resumed"):
            w.writerow([rec["row"][c] for c in BATCH_COLUMNS])
    return atomic_write_text(out, buf.getvalue())


class SummaryBuilder:
    """Dataset figures as clips finish, as ACL reports them: percentiles over clips, the worst
    clip with its frame and joint first.

    Examples
    --------
    >>> s = SummaryBuilder()
    >>> for i, cm in enumerate([1.0, 3.0, 2.0]):
    ...     s.add(ClipRecord(f"c{i}", "ok", None, "", (0, 99), {"source": f"c{i}", "n_frames_used": 100,
    ...           "n_keys": 4, "position_max_cm": cm, "mae": cm / 10, "position_max_frame": 7,
    ...           "position_max_joint": "Head"}))
    >>> d = s.to_json()
    >>> d["n_done"], d["worst"]["source"], d["position_max_cm_percentiles"]["50"]
    (3, 'c1', 2.0)
    """

    def __init__(self) -> None:
        self._pmax = array("d")
        self._mae = array("d")
        self._worst: list[tuple[float, int, dict[str, Any]]] = []
        self.n_frames = 0
        self.n_keys = 0
        self.counts = {"ok": 0, "resumed": 0, "failed": 0, "skipped": 0, "not_started": 0}
        self.failed: list[dict[str, Any]] = []
        self.skipped: list[dict[str, Any]] = []
        self.seconds = 0.0

    def add(self, rec: Record) -> None:
        """Count one record (``status`` ok, resumed, failed or skipped)."""
        self.counts[rec.status] += 1
        if isinstance(rec, Failure):
            self.failed.append({"source": rec.source, "exit_kind": rec.exit_kind, "error": rec.error})
            return
        if not isinstance(rec, ClipRecord):
            self.skipped.append({"source": rec.source, "reason": rec.reason})
            return
        if rec.status == "resumed":
            self.skipped.append({"source": rec.source, "reason": rec.reason})
        row = rec.row
        known = row["position_max_cm"] is not None  # None: a clip without bone lengths (AMASS, no body model)
        if known:
            self._pmax.append(float(row["position_max_cm"]))
        self._mae.append(float(row["mae"]))
        self.n_frames += int(row["n_frames_used"])
        self.n_keys += int(row["n_keys"])
        self.seconds += float(row.get("seconds") or 0.0)
        if not known:  # no cm error to rank it by: not among the worst
            return
        item = (float(row["position_max_cm"]), len(self._pmax), dict(row))
        if len(self._worst) < WORST:
            heapq.heappush(self._worst, item)
        else:
            heapq.heappushpop(self._worst, item)

    def to_json(self) -> dict[str, Any]:
        def pct(values: array) -> dict[str, float | None]:
            v = np.frombuffer(values, dtype=float) if len(values) else np.empty(0)
            return {str(q): (float(np.percentile(v, q)) if v.size else None) for q in PERCENTILES}

        worst = [row for _, _, row in sorted(self._worst, key=lambda t: (-t[0], t[1]))]
        done = self.counts["ok"] + self.counts["resumed"]
        return {
            "n_clips": done + self.counts["failed"] + self.counts["not_started"],
            "n_done": done,
            "n_resumed": self.counts["resumed"],
            "n_failed": self.counts["failed"],
            "n_not_started": self.counts["not_started"],
            "n_skipped": self.counts["skipped"],
            "n_frames": self.n_frames,
            "n_keys": self.n_keys,
            "compression_ratio": self.n_keys / self.n_frames if self.n_frames else None,
            "clip_seconds": round(self.seconds, 3),
            "position_max_cm_percentiles": pct(self._pmax),
            "mae_percentiles": pct(self._mae),
            "worst": (
                {k: worst[0][k] for k in ("source", "position_max_cm", "position_max_frame", "position_max_joint")}
                if worst
                else None
            ),
            "worst_clips": worst,
            "failed": self.failed,
            "skipped": self.skipped,
        }


def summary_lines(summary: Mapping[str, Any]) -> list[str]:
    """What a run did, for people: the counts, the worst clip, then one line per failure and per
    path skipped (a resumed clip is counted, not listed), from :meth:`SummaryBuilder.to_json`
    and the run's ``status``."""
    s = summary
    pm = s["position_max_cm_percentiles"]
    worst = s["worst"]
    lines = [
        f"{s['status']}: {s['n_done']} of {s['n_clips']} clips done ({s['n_resumed']} resumed), "
        f"{s['n_failed']} failed, {s['n_not_started']} not started, {s['n_skipped']} paths skipped; "
        f"{s['n_keys']} keys of {s['n_frames']} frames"
        + (
            f"; worst joint error per clip: median {pm['50']:.3g} cm, max {pm['100']:.3g} cm "
            f"({worst['source']} frame {worst['position_max_frame']}, {worst['position_max_joint']})"
            if worst
            else ""
        )
        + (
            f"; no joint position errors (no bone lengths: --body-model); MAE per clip: median "
            f"{s['mae_percentiles']['50']:.3g}"
            if not worst and s["mae_percentiles"]["50"] is not None
            else ""
        )
    ]
    lines += [f"failed ({f['exit_kind']}): {f['source']}: {f['error']}" for f in s["failed"]]
    lines += [f"skipped: {k['source']}: {k['reason']}" for k in s["skipped"] if not k["reason"].startswith("resumed")]
    return lines
