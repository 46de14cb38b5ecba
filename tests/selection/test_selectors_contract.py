"""Every registered selector keeps the keys contract (sorted, unique, ends, exact count)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from keyposes.embedding import embed
from keyposes.errors import SettingsError
from keyposes.selection import SELECTORS, Budget, Inputs, inputs_for, n_keys_for_rate, select

from builders import synthetic_clip

N_FRAMES = 80


def inputs(clip, method):
    # a method that embeds gets PCA here: fast and deterministic
    Y = embed(clip.channels, "pca") if "embedding" in SELECTORS[method].needs else None
    return inputs_for(clip, method, embedding=Y)


@pytest.fixture(scope="module")
def clip():
    return synthetic_clip()


@pytest.mark.parametrize("method", sorted(SELECTORS))
@pytest.mark.parametrize("n_keys", [2, 3, 9, 40, N_FRAMES])
def test_keys_contract(clip, method, n_keys):
    before = {name: np.array(getattr(clip, name)) for name in ("channels", "positions", "quaternions")}
    x = inputs(clip, method)
    keys = select(x, method, Budget(n_keys=n_keys))
    assert isinstance(keys, np.ndarray) and keys.dtype == np.int64
    assert keys.shape == (n_keys,)
    assert keys[0] == 0 and keys[-1] == N_FRAMES - 1
    assert np.all(np.diff(keys) > 0)  # sorted and unique
    again = select(x, method, Budget(n_keys=n_keys))
    np.testing.assert_array_equal(keys, again)  # deterministic
    for name, value in before.items():  # inputs untouched
        np.testing.assert_array_equal(getattr(clip, name), value)


@pytest.mark.parametrize("method", sorted(SELECTORS))
@pytest.mark.parametrize("bad", [0, 1, N_FRAMES + 1, 2.5, "3"])
def test_count_out_of_range_is_a_settings_error(clip, method, bad):
    x = inputs(clip, method)
    with pytest.raises(SettingsError):
        select(x, method, Budget(n_keys=bad))
    with pytest.raises(SettingsError):  # the selector's own check, behind the door
        SELECTORS[method].select(x, bad)


def test_select_by_rate_and_validation(clip):
    assert n_keys_for_rate(0.05, 80) == 4
    assert n_keys_for_rate(0.001, 80) == 2  # clamped
    x = inputs(clip, "greedy")
    assert select(x, "uniform", Budget(key_rate=0.1)).shape == (8,)
    with pytest.raises(SettingsError, match="unknown method"):
        select(x, "nope", Budget(n_keys=3))
    with pytest.raises(SettingsError, match="one of"):
        Budget(n_keys=3, key_rate=0.1)
    with pytest.raises(SettingsError, match="needs a number of keys"):
        select(x, "uniform")
    with pytest.raises(SettingsError, match="key_rate"):
        Budget(key_rate=1.5)
    with pytest.raises(SettingsError, match="needs embedding"):
        select(x, "curves", Budget(n_keys=4))
    with pytest.raises(SettingsError, match="takes no option"):
        select(x, "uniform", Budget(n_keys=4), kinds=("extrema",))


def test_an_exact_budget_is_asked_for_by_capability(clip):
    x = inputs(clip, "optimal")
    exact = select(x, "optimal", Budget(max_error=2.0, measure="max_abs"))  # no error function needed
    assert SELECTORS["optimal"].fewest is not None and exact[0] == 0
    with pytest.raises(SettingsError, match="needs the error"):
        select(x, "greedy", Budget(max_error=2.0, measure="max_abs"))


def test_inputs_hold_only_what_the_selector_needs(clip):
    x = inputs_for(clip, "greedy", features="positions")
    assert isinstance(x, Inputs) and x.embedding is None and x.quaternions is None
    np.testing.assert_array_equal(x.features, clip.feature_matrix("positions"))


def test_uniform_is_the_rounded_formula():
    from keyposes.selection.uniform import uniform_keys

    for n, k in [(10, 4), (343, 16), (7, 7), (1000, 2), (101, 11)]:
        keys = uniform_keys(n, k)
        expected = np.floor(np.arange(k) * (n - 1) / (k - 1) + 0.5)
        np.testing.assert_array_equal(keys, expected)
        assert np.all(np.diff(keys) > 0)
    np.testing.assert_array_equal(uniform_keys(101, 11), np.arange(0, 101, 10))


def test_registry_has_no_side_effects():
    # a fresh interpreter: importing every module of the package registers nothing, and the
    # registry pulls in no embedding or plotting library
    code = (
        "import sys, pkgutil, importlib, keyposes\n"
        "from keyposes.selection import SELECTORS\n"
        "before = dict(SELECTORS)\n"
        "heavy = [m for m in ('sklearn', 'openTSNE', 'matplotlib', 'dask') if m in sys.modules]\n"
        "for m in pkgutil.walk_packages(keyposes.__path__, 'keyposes.'):\n"
        "    if not m.name.startswith(('keyposes.__main__', 'keyposes.plot', 'keyposes.report')):\n"
        "        importlib.import_module(m.name)\n"
        "print(heavy, SELECTORS == before)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["[]", "True"]
