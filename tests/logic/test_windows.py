"""The window kernels (stlplan.logic.windows) against brute force: windows of every
width (around powers of two, and at least as long as the signal), offsets past the
end, ties everywhere, and the until scan at every block layout."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan.logic.windows import sliding, suffix, until_unbounded
from tests.logic.strategies import examples, ints, real_lists

INF = np.inf
IDENTITY = {np.minimum: INF, np.maximum: -INF}


def brute_sliding(op, x, a, b):
    """out[t] = op over x[t+a .. t+b], cut at the end, identity when empty: one
    reduction per sample."""
    n = len(x)
    out = np.empty(n)
    for t in range(n):
        hi = n - 1 if b is None else min(t + b, n - 1)
        out[t] = op.reduce(x[t + a: hi + 1], initial=IDENTITY[op])
    return out


@st.composite
def arrays(draw, n: int):
    """n values: drawn one by one when short (hypothesis shrinks them), from a seeded
    generator when long; small integers half of the time, so ties are everywhere."""
    if n <= 30:
        return np.array(draw(real_lists(n)), dtype=float)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        return rng.integers(-3, 4, size=n).astype(float)
    return rng.normal(0, 100, size=n)


sizes = st.one_of(ints(0, 12), ints(0, 40), ints(0, 300))


def brute_until(p, q):
    """out[s] = max over s' in [s, n) of min(q[s'], min(p[s:s'])), from the definition."""
    n = len(p)
    out = np.empty(n)
    for s in range(n):
        inner = np.concatenate([[INF], np.minimum.accumulate(p[s:n - 1])])  # min p[s:s']
        out[s] = np.max(np.minimum(q[s:], inner))
    return out


@st.composite
def windows(draw):
    n = draw(sizes)
    x = draw(arrays(n))
    a = draw(st.one_of(ints(0, 5), ints(0, n + 5)))
    width = draw(st.one_of(ints(0, 10), ints(0, 40), ints(0, n + 10)))
    b = draw(st.one_of(st.none(), st.just(a + width)))
    return x, a, b


@examples(400)
@given(windows(), st.sampled_from((np.minimum, np.maximum)))
def test_sliding_matches_brute_force(case, op):
    x, a, b = case
    before = x.copy()
    got = sliding(op, x, a, b)
    np.testing.assert_array_equal(got, brute_sliding(op, x, a, b))
    assert got.shape == x.shape
    np.testing.assert_array_equal(x, before)            # the input is not modified


@pytest.mark.parametrize("op", [np.minimum, np.maximum])
@pytest.mark.parametrize("w", [1, 2, 7, 8, 9, 10, 16, 17, 31, 32, 33])
def test_sliding_every_branch_boundary(op, w):
    # widths around powers of two (doubling runs) and small and odd ones
    rng = np.random.default_rng(w)
    for n in (1, w - 1, w, w + 1, 2 * w, 3 * w + 1, 100):
        if n < 1:
            continue
        x = rng.integers(-3, 4, size=n).astype(float)    # many ties
        for a in (0, 1, w, n):
            np.testing.assert_array_equal(sliding(op, x, a, a + w - 1),
                                          brute_sliding(op, x, a, a + w - 1))


def test_sliding_by_hand():
    x = np.array([3.0, -1, 2, 0, 5])
    np.testing.assert_array_equal(sliding(np.minimum, x, 0, 2), [-1, -1, 0, 0, 5])
    np.testing.assert_array_equal(sliding(np.maximum, x, 1, 2), [2, 2, 5, 5, -INF])
    np.testing.assert_array_equal(sliding(np.maximum, x, 2, None), [5, 5, 5, -INF, -INF])
    np.testing.assert_array_equal(sliding(np.minimum, x, 0, None), [-1, -1, 0, 0, 5])
    np.testing.assert_array_equal(sliding(np.minimum, x, 9, 12), [INF] * 5)
    assert len(sliding(np.minimum, np.array([]), 0, 3)) == 0


def test_suffix():
    np.testing.assert_array_equal(suffix(np.maximum, np.array([1.0, 3, 2, 0])), [3, 3, 2, 0])
    np.testing.assert_array_equal(suffix(np.minimum, np.array([1.0, 3, 2, 0])), [0, 0, 0, 0])


@st.composite
def until_cases(draw):
    n = draw(sizes)
    return draw(arrays(n)), draw(arrays(n))


@examples(300)
@given(until_cases())
def test_until_unbounded_matches_brute_force(case):
    p, q = case
    before = p.copy(), q.copy()
    got = until_unbounded(p, q)
    np.testing.assert_array_equal(got, brute_until(p, q))
    np.testing.assert_array_equal(p, before[0])
    np.testing.assert_array_equal(q, before[1])


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 15, 16, 17, 31, 32, 33, 63, 64, 65, 255, 256,
                               257, 4097])
def test_until_unbounded_block_sizes(n):
    # exact and ragged block layouts, one and several levels of blocks
    rng = np.random.default_rng(n)
    p, q = rng.integers(-3, 4, size=(2, n)).astype(float)
    np.testing.assert_array_equal(until_unbounded(p, q), brute_until(p, q))


def test_until_unbounded_by_hand():
    # u = [4, 3, -1, 5, 2], v = [-3, 1, 6, 0, 7]: see test_robustness.HAND
    p, q = np.array([4.0, 3, -1, 5, 2]), np.array([-3.0, 1, 6, 0, 7])
    np.testing.assert_array_equal(until_unbounded(p, q), [3, 3, 6, 5, 7])
    assert len(until_unbounded(np.array([]), np.array([]))) == 0
