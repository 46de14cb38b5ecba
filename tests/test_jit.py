import numba
import pytest

from keyposes._jit import njit


def test_falls_back_to_no_cache_where_numba_cannot_cache():
    ns = {}
    exec("def f(x):\n    return x + 1\n", ns)  # no source file: numba finds no cache locator
    with pytest.raises(RuntimeError, match="cannot cache"):
        numba.njit(cache=True)(ns["f"])
    assert njit(ns["f"])(1) == 2
    assert njit(fastmath=True)(ns["f"])(2.0) == 3.0
