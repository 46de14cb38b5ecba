"""The result of one extraction: one frozen value, one flat row, one JSON form.

:class:`Result` is what is kept (keys in file numbering, errors, settings); :class:`Extraction`
adds the arrays figures and the report draw. Every name of the JSON record and of the flat
row is spelled in this module only; the CLI, batch, the report and the figures read them
through :meth:`Result.row`, :meth:`Result.to_json` and the column tuples below.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from keyposes.clip import Clip
from keyposes.evaluation import Evaluation
from keyposes.foot_skate import SKATE_FIELDS
from keyposes.motion import Motion
from keyposes.selection import method_key
from keyposes.settings import Options, Settings
from keyposes.storage import stored_floats

__all__ = ["BATCH_COLUMNS", "COMPARE_COLUMNS", "TABLE_COLUMNS", "Errors", "Extraction", "Result"]

_POSITIONS = ("position_mean_cm", "position_p99_cm", "position_max_cm")
_WORST = ("position_max_frame", "position_max_joint")
_FEET_AND_TIME = ("skate_cm", "stance_drift_max_cm", "skating_ratio", "skating_ratio_original", "seconds")

#: Columns of the comparison table and CSV (after source and method).
TABLE_COLUMNS = ("n_keys", "stored_floats", "compression_ratio", "mae", "rmse", "max_abs", *_POSITIONS, *_FEET_AND_TIME)
#: One method's entry in a comparison record (``keyposes compare --json``).
COMPARE_COLUMNS = (
    "keys",
    "n_keys",
    "stored_floats",
    "compression_ratio",
    "mae",
    "rmse",
    "max_abs",
    *_POSITIONS,
    *_WORST,
    *_FEET_AND_TIME,
)
#: One clip's row in a batch summary (``summary.json`` and ``summary.csv``).
BATCH_COLUMNS = (
    "source",
    "n_frames_used",
    "n_keys",
    "stored_floats",
    "compression_ratio",
    "mae",
    *_POSITIONS,
    *_WORST,
    *_FEET_AND_TIME,
)


@dataclass(frozen=True)
class Errors:
    """What the keys lose, where, and in which unit (as ACL reports it: the worst value with
    its frame and joint). Frames are file frame numbers.

    Attributes
    ----------
    mae, rmse, max_abs : float
        The paper's channel errors of the linear rebuild: degrees for rotation channels, file
        length units for position channels (mixed, as the paper computes them).
    max_abs_frame : int
        File frame of ``max_abs``.
    max_abs_channel : str
        Channel of ``max_abs``, e.g. ``"LeftKnee.Xrotation"``.
    position_mean_cm, position_p99_cm, position_max_cm : float
        Joint position error of the rebuilt clip (``Settings.rebuild``), centimetres: mean and
        99th percentile over every frame and joint, and the largest.
    position_max_frame : int
        File frame of ``position_max_cm``.
    position_max_joint : str
        Joint of ``position_max_cm``.
    skate_cm : float or None
        Foot skate of the rebuild (:func:`keyposes.foot_skate.skate_cm`, PhysDiff's "Skate"):
        mean horizontal displacement per frame of the foot joints the original has in contact,
        cm. None for a clip without feet (or without a contact).
    stance_drift_max_cm : float or None
        The largest distance between a rebuilt foot joint and the original's over the
        original's contact frames, cm (:func:`keyposes.foot_skate.stance_drift_max_cm`).
    skating_ratio, skating_ratio_original : float or None
        GMD's skating ratio (:func:`keyposes.foot_skate.skating_ratio`) of the rebuild and of
        the original, fractions of the frame pairs.

    The five position entries are ``None`` (null in JSON) for a clip whose joint positions
    are not known (AMASS read without a body model): see :attr:`positions_known`.
    """

    mae: float
    rmse: float
    max_abs: float
    max_abs_frame: int
    max_abs_channel: str
    position_mean_cm: float | None
    position_p99_cm: float | None
    position_max_cm: float | None
    position_max_frame: int | None
    position_max_joint: str | None
    skate_cm: float | None = None
    stance_drift_max_cm: float | None = None
    skating_ratio: float | None = None
    skating_ratio_original: float | None = None

    #: The unit of each value.
    UNITS: ClassVar[dict[str, str]] = {
        "mae": "degrees / file units",
        "rmse": "degrees / file units",
        "max_abs": "degrees / file units",
        "max_abs_frame": "file frame",
        "max_abs_channel": "channel",
        "position_mean_cm": "cm",
        "position_p99_cm": "cm",
        "position_max_cm": "cm",
        "position_max_frame": "file frame",
        "position_max_joint": "joint",
        "skate_cm": "cm per frame",
        "stance_drift_max_cm": "cm",
        "skating_ratio": "fraction of frame pairs",
        "skating_ratio_original": "fraction of frame pairs",
    }

    @classmethod
    def from_evaluation(cls, ev: Evaluation, clip: Clip, channel_names: tuple[str, ...]) -> Errors:
        """The errors of ``ev``, its clip rows made file frames and its worst column named."""
        e = ev.errors
        channel = e["max_abs_channel"]
        if isinstance(channel, (int, np.integer)):
            channel = channel_names[int(channel)]
        return cls(
            mae=e["mae"],
            rmse=e["rmse"],
            max_abs=e["max_abs"],
            max_abs_frame=int(e["max_abs_frame"]) + clip.start,
            max_abs_channel=str(channel),
            position_mean_cm=e["position_mean_cm"],
            position_p99_cm=e["position_p99_cm"],
            position_max_cm=e["position_max_cm"],
            position_max_frame=None if e["position_max_frame"] is None else int(e["position_max_frame"]) + clip.start,
            position_max_joint=None if e["position_max_joint"] is None else str(e["position_max_joint"]),
            **{k: (None if e.get(k) is None else float(e[k])) for k in SKATE_FIELDS},
        )

    @property
    def positions_known(self) -> bool:
        """Whether joint position errors were measured (False: the clip has no bone lengths)."""
        return self.position_max_cm is not None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Result:
    """One method's keys on one clip and what they keep.

    Attributes
    ----------
    source : str or None
        The file read.
    format : str
        ``"bvh"``, ``"asf/amc"`` or ``"c3d"``.
    n_frames : int
        Frames in the file.
    frames_used : (int, int)
        First and last file frame used (the converter's T-pose first frame is left out by
        default).
    reference_frame : int or None
        The T-pose frame detected, file numbering.
    fps : float
    method : str
        The selector (a key of :data:`keyposes.selection.SELECTORS`).
    embedding : str or None
        The embedding, for methods that embed the frames.
    keys : tuple of int
        Key frames, **file numbering**, sorted.
    errors : Errors
    settings : Settings
    length_unit : str
    cm_per_unit : float
    seconds : float
        Run time, the embedding included.
    embedding_params : mapping or None
        Every setting the embedding ran with (defaults filled in).
    embedding_seconds : float or None
    values_per_key : int or None
        Values each key stores: the file's values per frame (channels; 3 per marker). With the
        key's time, what :attr:`stored_floats` counts (``None`` in a record written before it
        was kept).
    joint_budgets : mapping or None
    markers_never_seen : tuple of str
        Marker data: the markers with no sample in the frames used, left out of every error
        (the record's ``markers_never_seen``, present only when there are some).
    """

    source: str | None
    format: str
    n_frames: int
    frames_used: tuple[int, int]
    reference_frame: int | None
    fps: float
    method: str
    embedding: str | None
    keys: tuple[int, ...]
    errors: Errors
    settings: Settings
    length_unit: str
    cm_per_unit: float
    seconds: float
    embedding_params: Mapping[str, Any] | None = None
    embedding_seconds: float | None = None
    joint_budgets: Mapping[str, Any] | None = None
    values_per_key: int | None = None
    markers_never_seen: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "keys", tuple(int(k) for k in self.keys))
        object.__setattr__(self, "markers_never_seen", tuple(self.markers_never_seen))
        if self.joint_budgets is not None:
            object.__setattr__(self, "joint_budgets", Options(self.joint_budgets))
        object.__setattr__(self, "frames_used", tuple(int(f) for f in self.frames_used))
        object.__setattr__(self, "seconds", round(float(self.seconds), 4))
        if self.embedding_params is not None:
            object.__setattr__(self, "embedding_params", Options(self.embedding_params))
        if self.embedding_seconds is not None:
            object.__setattr__(self, "embedding_seconds", round(float(self.embedding_seconds), 4))

    @property
    def key(self) -> str:
        """The result's name in comparisons: ``"curves:tsne"``, ``"optimal"``."""
        return method_key(self.method, self.embedding)

    @property
    def n_keys(self) -> int:
        return len(self.keys)

    @property
    def interpolation(self) -> str:
        """How the keys are played between them: ``"linear"`` or ``"cubic"`` (the settings')."""
        return str(getattr(self.settings, "interpolation", "linear"))

    @property
    def stored_floats(self) -> int | None:
        """Floats the whole-pose keys store: ``n_keys x (1 + values_per_key)``, three values per
        component for cubic keys (:func:`keyposes.storage.stored_floats`); ``None`` when the
        values per key are not known (an older record)."""
        if self.values_per_key is None:
            return None
        return stored_floats(self.n_keys, self.values_per_key, self.interpolation)

    @property
    def n_frames_used(self) -> int:
        return self.frames_used[1] - self.frames_used[0] + 1

    @property
    def compression_ratio(self) -> float:
        """Keys per frame used."""
        return self.n_keys / self.n_frames_used

    def row(self) -> dict[str, Any]:
        """The one flat row (CLI table and CSV, batch summary, report): source, method key,
        counts, every error, run time. Consumers pick columns (:data:`TABLE_COLUMNS`, ...)."""
        return {
            "source": self.source,
            "method": self.key,
            "keys": list(self.keys),
            "n_frames_used": self.n_frames_used,
            "n_keys": self.n_keys,
            "stored_floats": self.stored_floats,
            "compression_ratio": self.compression_ratio,
            **self.errors.to_json(),
            "seconds": self.seconds,
        }

    def to_json(self) -> dict[str, Any]:
        """The ``.keys.json`` record (the first release's layout, plus ``settings``)."""
        s, b = self.settings, self.settings.budget
        counted = b.n_keys is not None or b.key_rate is not None
        params: dict[str, Any] = {
            "budget": {
                "n_keys": self.n_keys if counted else None,
                "key_rate": b.key_rate,
                "max_error": b.max_error,
                "error_measure": b.measure,
            },
            "rebuild": s.rebuild,
            "keep_reference_frame": s.keep_reference_frame,
            "selector": Options(s.selector_options).to_dict(),
        }
        if self.embedding_params is not None:
            params["embedding"] = Options(self.embedding_params).to_dict()
            params["embedding_seconds"] = self.embedding_seconds
        if self.joint_budgets is not None:
            params["joint_budgets"] = Options(self.joint_budgets).to_dict()
        return {
            "source": self.source,
            "format": self.format,
            "n_frames": self.n_frames,
            "frames_used": list(self.frames_used),
            "reference_frame": self.reference_frame,
            "fps": self.fps,
            "method": self.method,
            "embedding": self.embedding,
            "features": s.features,
            "params": params,
            "random_state": s.random_state,
            "keys": list(self.keys),
            "n_keys": self.n_keys,
            "values_per_key": self.values_per_key,
            "stored_floats": self.stored_floats,
            "compression_ratio": self.compression_ratio,
            "errors": self.errors.to_json(),
            "length_unit": self.length_unit,
            "cm_per_unit": self.cm_per_unit,
            "seconds": self.seconds,
            "settings": s.to_dict(),
            # only when there are some, so that every other record keeps its keys
            **({"markers_never_seen": list(self.markers_never_seen)} if self.markers_never_seen else {}),
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Result:
        """The result a record of :meth:`to_json` holds: ``from_json(r.to_json()) == r``.

        Examples
        --------
        >>> import json, keyposes as kp
        >>> r = kp.extract(kp.read(kp.sample_path()), kp.Settings(method="uniform", budget=kp.Budget(n_keys=5))).result
        >>> kp.Result.from_json(json.loads(json.dumps(r.to_json()))) == r
        True
        >>> r.row()["position_max_joint"], r.keys
        ('LeftToeBase', (1, 87, 172, 258, 343))
        """
        params = d.get("params", {})
        emb = params.get("embedding")
        return cls(
            source=d["source"],
            format=d["format"],
            n_frames=d["n_frames"],
            frames_used=tuple(d["frames_used"]),
            reference_frame=d["reference_frame"],
            fps=d["fps"],
            method=d["method"],
            embedding=d["embedding"],
            keys=tuple(d["keys"]),
            errors=Errors(**d["errors"]),
            settings=Settings.from_dict(d["settings"]),
            length_unit=d["length_unit"],
            cm_per_unit=d["cm_per_unit"],
            seconds=d["seconds"],
            embedding_params=emb,
            embedding_seconds=params.get("embedding_seconds") if emb is not None else None,
            joint_budgets=params.get("joint_budgets"),
            values_per_key=d.get("values_per_key"),
            markers_never_seen=tuple(d.get("markers_never_seen", ())),
        )

    @classmethod
    def of(
        cls,
        motion: Motion,
        clip: Clip,
        keys: NDArray[np.int64],
        ev: Evaluation,
        settings: Settings,
        *,
        seconds: float,
        embedding_seconds: float | None = None,
    ) -> Result:
        """The result of ``keys`` (clip rows) on ``clip`` of ``motion``."""
        embeds = settings.embeds
        channel_names = motion.channel_names
        if clip.unseen:  # the clip's columns are the seen markers' only
            channel_names = tuple(f"{m}.{axis}" for m in clip.joint_names for axis in "XYZ")
        return cls(
            source=motion.source,
            format=motion.format,
            n_frames=motion.n_frames,
            frames_used=(clip.start, clip.start + clip.n_frames - 1),
            reference_frame=motion.reference_frame,
            fps=motion.fps,
            method=settings.method,
            embedding=settings.embedding if embeds else None,
            keys=tuple(int(k) + clip.start for k in keys),
            errors=Errors.from_evaluation(ev, clip, channel_names),
            settings=settings,
            length_unit=motion.length_unit,
            cm_per_unit=motion.cm_per_unit,
            seconds=seconds,
            embedding_params=settings.embedding_params() if embeds else None,
            embedding_seconds=embedding_seconds if embeds else None,
            joint_budgets=joint_budgets(clip, settings),
            values_per_key=int(motion.values.shape[1]),
            markers_never_seen=clip.unseen,
        )


def joint_budgets(clip: Clip, settings: Settings) -> dict[str, Any] | None:
    """Which joints a cm budget or a position objective counted, with each one's budget in cm
    and the joints left out (``params.joint_budgets`` of the record); ``None`` where no joint
    budget applies (channel budgets and objectives, marker data)."""
    opts = settings.selector_options
    parts = {k: opts[k] for k in ("groups", "joints", "exclude") if k in opts}
    b = settings.budget
    cm_budget = b.max_error is not None and b.measure == "position_max_cm"
    if clip.skeleton is None or not (cm_budget or parts or str(opts.get("objective", "")).startswith("position")):
        return None
    from keyposes.selection.optimal.joint_groups import budget_weights

    default = b.max_error if cm_budget and b.max_error is not None else 1.0
    record = budget_weights(clip.skeleton, default, **parts).record(clip.joint_names)
    if not cm_budget:  # a count: the numbers are relative weights, not cm
        record = {"relative_weights": record["joint_budgets_cm"], "joints_left_out": record["joints_left_out"]}
    return record


@dataclass(frozen=True, eq=False)
class Extraction:
    """A :class:`Result` with the arrays the figures and the report draw.

    Keys are file frame numbers (:attr:`keys`, as in the result). Every array is indexed by
    **clip row**: row ``i`` is file frame ``clip.start + i`` (:attr:`frames`), and
    :attr:`key_rows` gives the keys as rows.

    Attributes
    ----------
    result : Result
    clip : Clip
        The frames used.
    Y : ndarray of shape (n_rows, n_components) or None
        The embedding, for methods that embed.
    curves : ndarray of shape (n_rows, n_components) or None
        The smoothed characteristic curves of ``Y``.
    rebuilt_positions : ndarray of shape (n_rows, n_joints, 3)
        Joint positions rebuilt from the keys, cm.
    channel_error : ndarray of shape (n_rows,)
        Mean absolute channel error of each row (degrees and file units).
    position_error : ndarray of shape (n_rows,)
        Mean joint position error of each row, cm.
    """

    result: Result
    clip: Clip
    Y: NDArray[np.float64] | None
    curves: NDArray[np.float64] | None
    rebuilt_positions: NDArray[np.float64]
    channel_error: NDArray[np.float64]
    position_error: NDArray[np.float64]

    @property
    def keys(self) -> NDArray[np.int64]:
        """Key frames, file numbering."""
        return np.asarray(self.result.keys, dtype=np.int64)

    @property
    def key_rows(self) -> NDArray[np.int64]:
        """Key frames as rows of the arrays (``keys - start``)."""
        return self.keys - self.clip.start

    @property
    def frames(self) -> NDArray[np.int64]:
        """The file frame of each row."""
        return self.clip.start + np.arange(self.clip.n_frames)

    @property
    def start(self) -> int:
        """File frame of row 0."""
        return self.clip.start

    @property
    def source(self) -> str | None:
        return self.result.source

    @property
    def method(self) -> str:
        return self.result.method

    @property
    def key_name(self) -> str:
        """The result's name, ``"curves:tsne"`` or the method."""
        return self.result.key

    @property
    def embedding_name(self) -> str | None:
        return self.result.embedding

    @property
    def fps(self) -> float:
        return self.clip.fps

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.clip.joint_names

    @property
    def parents(self) -> NDArray[np.int64] | None:
        return None if self.clip.skeleton is None else self.clip.skeleton.parents

    @property
    def positions(self) -> NDArray[np.float64]:
        """Joint positions of the frames used, cm, shape (n_rows, n_joints, 3)."""
        return self.clip.positions
