"""Length units from the rest pose, and the converters' reference frame, on every file."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_bvh_files

from keyposes.io import read
from keyposes.motion import Skeleton
from keyposes.reference import OUTLIER_RATIO, detect_reference_frame
from keyposes.units import UNITS, detect_length_unit, rest_extent

EXPECTED_UNIT = {
    "cmu": "cmu",
    "cmu_3dsmax_friendly": "cmu",
    "cmu_daz_friendly": "cm",
    "bandai_namco": "cm",
    "brekel": "cm",
    "pymo": "in",
}
EXPECTED_REFERENCE = {
    "cmu": 0,
    "cmu_daz_friendly": 0,
    "cmu_3dsmax_friendly": None,
    "bandai_namco": None,
    "brekel": None,
    "pymo": None,
}


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_units_and_reference_on_every_file(shared_data, path):
    m = read(path)
    group = path.parent.name
    assert m.length_unit == EXPECTED_UNIT[group]
    assert m.cm_per_unit == UNITS[m.length_unit]
    # Whatever the unit, the skeleton comes out human-sized.
    assert 120 <= rest_extent(m.skeleton) * m.cm_per_unit <= 260
    assert m.reference_frame == EXPECTED_REFERENCE[group]


def test_cmu_unit_value():
    assert UNITS["cmu"] == pytest.approx(5.644444, rel=1e-6)


def chain(height, n=5):
    return Skeleton(
        names=tuple(f"j{i}" for i in range(n)),
        parents=np.arange(n) - 1,
        offsets=np.array([[0, 0, 0]] + [[0, height / (n - 1), 0]] * (n - 1)),
        channels=(("Xrotation",),) * n,
    )


@pytest.mark.parametrize("height_cm", [150, 170, 200])
@pytest.mark.parametrize("unit", list(UNITS))
def test_detects_each_unit_for_adult_heights(unit, height_cm):
    assert detect_length_unit(chain(height_cm / UNITS[unit])) == (unit, UNITS[unit])


def test_degenerate_skeleton_is_unknown():
    assert detect_length_unit(chain(0.0)) == ("unknown", 1.0)


def tpose_clip(first_pose, n=200, seed=0):
    rng = np.random.default_rng(seed)
    sk = Skeleton(
        names=("root", "a"),
        parents=[-1, 0],
        offsets=np.zeros((2, 3)),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
            ("Zrotation", "Yrotation", "Xrotation"),
        ),
    )
    walk = np.cumsum(rng.normal(0, 0.3, size=(n, 9)), axis=0) + 30.0
    walk[0] = first_pose
    return walk, sk


def test_reference_rule_needs_both_whole_numbers_and_an_outlier():
    whole_far = [1, 2, 3, 0, 0, 0, -21, 0, 0]
    values, sk = tpose_clip(whole_far)
    assert detect_reference_frame(values, sk) == 0
    # Same pose, but the clip starts there and moves away smoothly: not a reference.
    smooth = values.copy()
    smooth[1:] = smooth[1:] - smooth[1] + smooth[0] + np.cumsum(np.full((len(smooth) - 1, 9), 0.01), axis=0)
    assert detect_reference_frame(smooth, sk) is None
    # An outlier that is not whole-numbered (a glitch in the capture): not a reference.
    glitch = values.copy()
    glitch[0, 3:6] = [0.5, 1.25, -3.75]
    assert detect_reference_frame(glitch, sk) is None
    # Just under / over the outlier ratio: a whole-numbered root, and one
    # joint moved so that the mean step is exactly factor * OUTLIER_RATIO * typical.
    steps = np.abs(np.diff(values[:, 3:], axis=0)).mean(axis=1)
    typical = np.median(steps[1:])
    for factor, expected in [(0.8, None), (1.5, 0)]:
        v = values.copy()
        v[0, 3:] = v[1, 3:]
        v[0, 3:6] = np.round(v[1, 3:6])
        v[0, 6] += factor * OUTLIER_RATIO * typical * 6 - np.abs(v[0, 3:6] - v[1, 3:6]).sum()
        assert detect_reference_frame(v, sk) == expected


def test_reference_edge_cases():
    values, sk = tpose_clip([0] * 9)
    assert detect_reference_frame(values[:2], sk) is None
    assert detect_reference_frame(values, None) is None
    assert detect_reference_frame(np.zeros((50, 9)), sk) is None  # still clip
