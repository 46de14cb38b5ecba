import numpy as np
import pytest

from keyposes import metrics


def test_identical_inputs_have_zero_error():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20, 7)) * 100
    rot = np.array([False, False, False, True, True, True, True])
    e = metrics.channel_errors(X, X.copy(), rot)
    assert e["mae"] == 0 and e["rmse"] == 0 and e["max_abs"] == 0
    P = rng.normal(size=(20, 4, 3))
    p = metrics.position_errors(P, P.copy())
    assert p["position_mean_cm"] == 0 and p["position_max_cm"] == 0


def test_rotation_channels_compare_as_angles():
    X = np.array([[359.0, 359.0], [0.0, 0.0]])
    Xr = np.array([[-1.0, -1.0], [360.0, 360.0]])
    e = metrics.channel_errors(X, Xr, np.array([True, False]))
    # column 0 is an angle: both differences are whole turns; column 1 is a length
    assert e["max_abs"] == pytest.approx(360.0)
    assert e["max_abs_channel"] == 1
    assert e["mae"] == pytest.approx(360.0 / 2)
    d = metrics.angle_difference(np.array([179.0, -179.0]), np.array([-179.0, 179.0]))
    np.testing.assert_allclose(d, [-2.0, 2.0])


def test_mae_matches_the_papers_formula_computed_independently():
    rng = np.random.default_rng(1)
    X = rng.uniform(-170, 170, size=(50, 96))
    Xr = X + rng.normal(scale=3, size=X.shape)
    rot = np.ones(96, dtype=bool)
    rot[:3] = False
    e = metrics.channel_errors(X, Xr, rot)
    total = 0.0
    for n in range(X.shape[0]):
        for c in range(96):
            d = Xr[n, c] - X[n, c]
            if rot[c]:
                d = (d + 180) % 360 - 180
            total += abs(d)
    assert e["mae"] == pytest.approx(total / (50 * 96), rel=1e-12)
    assert e["rmse"] >= e["mae"]


def test_largest_error_is_located():
    X = np.zeros((10, 3))
    Xr = X.copy()
    Xr[6, 2] = 5.0
    e = metrics.channel_errors(X, Xr, np.zeros(3, bool), channel_names=("a", "b", "c"))
    assert (e["max_abs_frame"], e["max_abs_channel"], e["max_abs"]) == (6, "c", 5.0)


def test_position_errors_in_centimetres_with_worst_joint():
    P = np.zeros((100, 3, 3))
    Pr = P.copy()
    Pr[:, 1, 0] = 1.0  # every frame: joint 1 off by 1 cm
    Pr[42, 2] = [3.0, 4.0, 0.0]  # one frame: joint 2 off by 5 cm
    p = metrics.position_errors(P, Pr, ("root", "knee", "toe"))
    assert p["position_max_cm"] == pytest.approx(5.0)
    assert (p["position_max_frame"], p["position_max_joint"]) == (42, "toe")
    assert p["position_mean_cm"] == pytest.approx((100 * 1 + 5) / 300)
    assert 1.0 <= p["position_p99_cm"] <= 5.0


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        metrics.channel_errors(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros(2, bool))
    with pytest.raises(ValueError):
        metrics.position_errors(np.zeros((3, 2, 3)), np.zeros((3, 3, 3)))
