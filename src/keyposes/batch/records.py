"""What a batch run records for each path: a clip done (:class:`ClipRecord`), a clip that failed
(:class:`Failure`) or a path passed over (:class:`Skipped`). Each is one line of
``records.jsonl`` (:meth:`to_json`), and :func:`from_json` reads one back.

Frozen and picklable: the records travel back from worker processes and Dask workers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["EXIT_KINDS", "ClipRecord", "Failure", "Record", "Skipped", "from_json"]

#: How a clip can fail (:attr:`Failure.exit_kind`).
EXIT_KINDS = (
    "format-error",
    "settings-error",
    "os-error",
    "exception",
    "signal",
    "exit",
    "timeout",
    "interrupted",
    "worker-lost",
)


@dataclass(frozen=True)
class ClipRecord:
    """A clip done in this run (``status="ok"``) or found complete from an earlier one
    (``"resumed"``, with its ``reason``).

    Attributes
    ----------
    source : str
        The clip's file.
    status : str
        ``"ok"`` or ``"resumed"``.
    output : str or None
        Its ``.keys.json`` (``None`` when not written).
    input_sha256 : str
        SHA-256 of the file(s) it was read from.
    keys : tuple of int
        The key frames, file numbering.
    row : mapping
        Its summary row (:data:`keyposes.result.BATCH_COLUMNS`).
    seconds : float or None
        Wall time of the task (``None`` for a resumed clip).
    reason : str or None
        Why it was not run again (``"resumed"`` only).
    """

    source: str
    status: str
    output: str | None
    input_sha256: str
    keys: tuple[int, ...]
    row: Mapping[str, Any]
    seconds: float | None = None
    reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The ledger line (``records.jsonl``)."""
        d: dict[str, Any] = {
            "source": self.source,
            "status": self.status,
            "output": self.output,
            "input_sha256": self.input_sha256,
            "keys": list(self.keys),
            "row": dict(self.row),
        }
        if self.seconds is not None:
            d["seconds"] = self.seconds
        if self.reason is not None:
            d["reason"] = self.reason
        return d


@dataclass(frozen=True)
class Failure:
    """A clip that failed: its file, how (:data:`EXIT_KINDS`), the one-line error and the
    seconds it ran (when known)."""

    source: str
    exit_kind: str
    error: str
    seconds: float | None = None
    status: str = "failed"

    def to_json(self) -> dict[str, Any]:
        """The ledger line (``records.jsonl``)."""
        d: dict[str, Any] = {
            "source": self.source,
            "status": self.status,
            "exit_kind": self.exit_kind,
            "error": self.error,
        }
        if self.seconds is not None:
            d["seconds"] = self.seconds
        return d


@dataclass(frozen=True)
class Skipped:
    """A path that is not processed, and why (one line)."""

    path: str
    reason: str
    status: str = "skipped"

    @property
    def source(self) -> str:
        return self.path

    def to_json(self) -> dict[str, str]:
        """The ledger line (``records.jsonl``)."""
        return {"source": self.path, "status": "skipped", "reason": self.reason}


Record = ClipRecord | Failure | Skipped


def from_json(d: Mapping[str, Any]) -> Record:
    """The record of a ledger line (as :meth:`ClipRecord.to_json` and the others write it).

    Examples
    --------
    >>> rec = Failure("a.bvh", "timeout", "took over 5 s", 5.0)
    >>> from_json(rec.to_json()) == rec
    True
    """
    status = d["status"]
    if status == "failed":
        return Failure(d["source"], d["exit_kind"], d["error"], d.get("seconds"))
    if status == "skipped":
        return Skipped(d["source"], d["reason"])
    return ClipRecord(
        d["source"],
        status,
        d.get("output"),
        d["input_sha256"],
        tuple(d["keys"]),
        dict(d["row"]),
        d.get("seconds"),
        d.get("reason"),
    )
