"""The exact optimum: the keys that minimise the rebuild error, or the fewest within a budget.

One door, the registry entry :data:`SELECTOR`, and two cost families behind it, each with its
Python side and its numba kernels:

:mod:`.channels` (kernels in :mod:`._channel_kernels`)
    The clip's feature matrix rebuilt by linear interpolation: the total squared error
    (``objective="sse"``, the default) or the worst frame error (``"max"``) for every count
    at once, and the exact fewest keys within a largest channel error (``max_abs``).
:mod:`.positions` (costs and proofs in :mod:`.position_cost`, kernels in :mod:`._position_kernels`)
    Joint positions in cm on the clip played back (slerped rotations): the worst or total
    squared joint error for every count (``objective="position_max"`` or ``"position_sse"``),
    and the exact fewest keys within a cm budget (``position_max_cm``), with per-part budgets
    from :mod:`.joint_groups`.

:mod:`.reference` holds the brute-force oracles the tests check both against. The families are
imported on first use, so that ``import keyposes`` loads no numba.
"""

from __future__ import annotations

import warnings

import numpy as np

from keyposes.errors import CapNotCertifiedWarning, SettingsError
from keyposes.options import Option
from keyposes.selection._protocol import Inputs, Selector
from keyposes.selection.optimal._common import CHANNEL_OBJECTIVES, NORMS

__all__ = ["CHANNEL_OBJECTIVES", "OPTIONS", "POSITION_OBJECTIVES", "SELECTOR"]

#: Objectives measured on joint positions (cm) under the played rebuild (slerped rotations,
#: lerped translations), by :mod:`.positions`; the others are the channel objectives of
#: :func:`.channels.optimal_path`.
POSITION_OBJECTIVES = {"position_max": "max", "position_sse": "sse"}
#: Options of the position-space objectives and budgets only: per-part budgets.
_POSITION_OPTIONS = ("groups", "joints", "exclude")


def _position_options(options: dict) -> dict:
    """The options of :mod:`.positions`' adapters (objective translated)."""
    out = {k: v for k, v in options.items() if k in _POSITION_OPTIONS or k == "max_segment"}
    if options.get("objective") in POSITION_OBJECTIVES:
        out["objective"] = POSITION_OBJECTIVES[options["objective"]]
    return out


def _settings_errors(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, its refusals of a budget or an option (``ValueError``, e.g. an
    unknown joint group or every joint left out) as ``SettingsError``."""
    try:
        return fn(*args, **kwargs)
    except SettingsError:
        raise
    except ValueError as exc:
        raise SettingsError(str(exc)) from None


def _channel_options(options: dict) -> dict:
    if any(k in options for k in _POSITION_OPTIONS):
        raise SettingsError(
            f"{', '.join(k for k in _POSITION_OPTIONS if k in options)}: per-part budgets go with "
            "a position objective or a cm budget (objective position_max or position_sse, or "
            "--max-error with measure position_max_cm)"
        )
    return options


def _select(x: Inputs, n_keys: int, /, **options) -> np.ndarray:
    return _by_count(x, n_keys, **options)(n_keys)


def _by_count(x: Inputs, max_keys: int, /, **options):
    """One dynamic programme gives the optimum for every count at once."""
    if options.get("objective") in POSITION_OBJECTIVES:
        from keyposes.selection.optimal import positions

        popts = _position_options(options)
        ppath = _settings_errors(positions.by_count_path, x, max_keys, **popts)
        return _warn_uncertified(ppath.keys, ppath.exact_counts, popts.get("max_segment"))
    from keyposes.selection.optimal.channels import optimal_path

    o = _channel_options(options)
    path = optimal_path(
        x.features,
        max_keys=max_keys,
        objective=o.get("objective", "sse"),
        norm=o.get("norm", "l2"),
        max_segment=o.get("max_segment"),
    )
    return _warn_uncertified(path.keys, path.exact_counts, o.get("max_segment"))


def _path(x: Inputs, max_keys: int, /, **options):
    """``(errors, keys_of, summed)`` of the programme for every count (the door's ``path``)."""
    if options.get("objective") in POSITION_OBJECTIVES:
        from keyposes.selection.optimal import positions

        popts = _position_options(options)
        ppath = _settings_errors(positions.by_count_path, x, max_keys, **popts)
        keys = _warn_uncertified(ppath.keys, ppath.exact_counts, popts.get("max_segment"))
        return ppath.errors, keys, ppath.objective == "sse"
    from keyposes.selection.optimal.channels import optimal_path

    o = _channel_options(options)
    objective = o.get("objective", "sse")
    path = optimal_path(
        x.features, max_keys=max_keys, objective=objective, norm=o.get("norm", "l2"), max_segment=o.get("max_segment")
    )
    return path.errors, _warn_uncertified(path.keys, path.exact_counts, o.get("max_segment")), objective == "sse"


def _warn_uncertified(keys_of, exact_counts, max_segment):
    """``keys_of``, warning (:class:`CapNotCertifiedWarning`) for a count not proved optimal."""

    def keys(n_keys: int) -> np.ndarray:
        out = keys_of(n_keys)
        if not exact_counts[n_keys]:
            warnings.warn(
                f"optimal with max_segment={max_segment}: the {n_keys} keys are the best with segments "
                f"of at most {max_segment} frames, not proved optimal over all key sets (a longer "
                "segment could do better; raise --max-segment or drop it for the exact optimum)",
                CapNotCertifiedWarning,
                stacklevel=2,
            )
        return out

    return keys


def _fewest(
    x: Inputs, max_error: float, measure: str, /, *, frame_budgets=None, min_spacing: int = 1, **options
) -> np.ndarray | None:
    """The exact fewest keys, where one programme gives them: for the worst joint error in cm
    (``position_max_cm``, on skeletal clips) the position-space search of
    :mod:`.positions`, whatever the objective chosen for counts, with per-frame budgets and a
    least spacing; for the largest channel error (``max_abs``, default objective) the channel
    minimax programme. ``None`` otherwise (the caller then searches counts)."""
    if measure == "position_max_cm" and x.quaternions is not None and x.skeleton is not None:
        from keyposes.selection.optimal import positions

        opts = _position_options(options)
        opts.pop("objective", None)
        return _settings_errors(
            positions.fewest, x, max_error, measure, frame_budgets=frame_budgets, min_spacing=min_spacing, **opts
        )
    if measure != "max_abs" or options or frame_budgets is not None or min_spacing > 1:
        return None
    from keyposes.selection.optimal.channels import fewest_keys_max

    return fewest_keys_max(x.features, max_error, norm="linf")


def _check(options) -> None:
    """What the table cannot say: the position programmes take ``max_segment`` as an ``int`` only
    (the channel programme also takes a whole float)."""
    m = options.get("max_segment")
    if options.get("objective") in POSITION_OBJECTIVES and m is not None and not isinstance(m, int):
        raise SettingsError(f"max_segment must be a positive whole number of frames, got {m!r}")


def _end_effectors(cm: float) -> dict[str, float]:
    return {"end_effectors": cm}


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


#: The options of the optimum; ``groups``, ``joints`` and ``exclude`` go with a position
#: objective or a cm budget only (:mod:`.joint_groups`).
OPTIONS = (
    Option(
        "objective",
        "choice",
        "sse",
        "what a count minimises: the channels' squared error (sse) or worst error "
        "(max), or the joints' worst (position_max) or squared (position_sse) error in cm on the clip played "
        "back (slerped rotations)",
        choices=(*CHANNEL_OBJECTIVES, *POSITION_OBJECTIVES),
        flag="--objective",
    ),
    Option(
        "norm",
        "choice",
        "l2",
        "the frame error of the channel objective max: Euclidean over the channels (l2) or the largest one (linf)",
        choices=NORMS,
    ),
    Option(
        "max_segment",
        "int",
        None,
        "longest gap between keys the count programmes consider (faster on long "
        "clips; the result says for which counts it is still exact)",
        unit="frames",
        low=1,
        none=True,
        strict=True,
        rule="a positive whole number of frames",
        flag="--max-segment",
        metavar="FRAMES",
    ),
    Option(
        "groups",
        "any",
        None,
        "per-group budgets in cm beside the budget, by group name (joint_groups.GROUPS "
        "or end_effectors), e.g. {'end_effectors': 3}",
        unit="cm",
        flag="--end-effectors",
        metavar="CM",
        cli_kind="float",
        from_cli=_end_effectors,
        flag_help="with a cm budget or a position objective: another budget in cm for the hands, fingers, feet "
        "and head (e.g. --max-error 1 --end-effectors 3)",
    ),
    Option("joints", "any", None, "per-joint budgets in cm, by joint name", unit="cm"),
    Option(
        "exclude",
        "any",
        (),
        "joint groups (spine_head, arms, hands, fingers, legs, feet, end_effectors) or joint names left out",
        flag="--exclude",
        metavar="NAMES",
        cli_kind="str",
        from_cli=_names,
        flag_help="with a cm budget or a position objective: joint groups (spine_head, arms, hands, fingers, "
        "legs, feet, end_effectors) or joint names left out, comma-separated (e.g. fingers: CMU's "
        "finger and thumb joints)",
    ),
)

SELECTOR = Selector(
    _select,
    needs=("features",),
    uses=("positions", "quaternions"),
    options=OPTIONS,
    check_options=_check,
    by_count=_by_count,
    fewest=_fewest,
    fewest_within=True,
    path=_path,
    summary="the exact optimum; docs/selectors.md",
)
