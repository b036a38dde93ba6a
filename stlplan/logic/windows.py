"""Sliding-window min/max and the until scan: O(n), vectorised, no per-sample loops.

Every function works on a signal ``x`` of n samples and a forward window of
steps [t+a, t+b]; windows are truncated at the last sample (an empty window gives
the identity: +inf for min, -inf for max). Callers that need exact values slice
off the samples whose window ran past the end (see ``robustness.py``).
"""

from __future__ import annotations

import numpy as np

_IDENTITY = {np.minimum: np.inf, np.maximum: -np.inf}


def _shift(y: np.ndarray, a: int, fill: float) -> np.ndarray:
    """``out[t] = y[t + a]``, ``fill`` past the end."""
    if a == 0:
        return y
    out = np.full_like(y, fill)
    if a < len(y):
        out[: len(y) - a] = y[a:]
    return out


def suffix(op: np.ufunc, x: np.ndarray) -> np.ndarray:
    """``out[t] = op over x[t:]``."""
    return op.accumulate(x[::-1])[::-1]


def sliding(op: np.ufunc, x: np.ndarray, a: int, b: int | None) -> np.ndarray:
    """``out[t] = op over x[t+a .. t+b]`` (``b`` None: to the end). van Herk/Gil-Werman:
    per block of w = b-a+1 samples, one prefix and one suffix accumulate, so about
    three passes over the data whatever w is (van Herk 1992; Gil, Werman 1993)."""
    n = len(x)
    fill = _IDENTITY[op]
    if n == 0:
        return x.copy()
    if b is None or b - a + 1 >= n:
        return _shift(suffix(op, x), a, fill)
    w = b - a + 1
    if w <= 8:                               # a few shifted copies beat the block layout
        out = x.copy()
        for k in range(1, w):
            op(out[:-k], x[k:], out=out[:-k])
        return _shift(out, a, fill)
    nb = -(-n // w) + 1                      # one spare block for windows that run off the end
    padded = np.full(nb * w, fill)
    padded[:n] = x
    blocks = padded.reshape(nb, w)
    pre = op.accumulate(blocks, axis=1).ravel()
    suf = op.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    out = op(suf[:n], pre[w - 1: w - 1 + n])
    return _shift(out, a, fill)


def _compose_scan(A: np.ndarray, B: np.ndarray) -> None:
    """In place, along the last axis: turn the maps f_s(u) = max(A_s, min(B_s, u)) into
    f_s o f_s+1 o ... o f_end (Hillis-Steele doubling; composition of two such maps is
    again one: (A1, B1) o (A2, B2) = (max(A1, min(B1, A2)), min(B1, B2)))."""
    n = A.shape[-1]
    d = 1
    while d < n:
        t = np.minimum(B[..., :-d], A[..., d:])
        np.maximum(A[..., :-d], t, out=A[..., :-d])
        B[..., :-d] = np.minimum(B[..., :-d], B[..., d:])
        d *= 2


def until_unbounded(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``out[s] = max over s' in [s, n) of min(q[s'], min(p[s:s']))`` (half-open inner
    range, as DESIGN.md fixes). The recurrence U(s) = max(q_s, min(p_s, U(s+1))) is a
    chain of clamp maps; we scan it in blocks of about sqrt(n): log2(sqrt n) doubling
    rounds inside the blocks, the same on the block heads, one pass to join them."""
    n = len(p)
    if n == 0:
        return q.copy()
    w = 1 << max(1, int(np.ceil(np.log2(np.sqrt(n)))))
    nb = -(-n // w)
    A = np.full(nb * w, -np.inf)
    B = np.full(nb * w, np.inf)
    A[:n], B[:n] = q, p
    A, B = A.reshape(nb, w), B.reshape(nb, w)
    _compose_scan(A, B)                       # now: map from s to its block's end
    heads_A, heads_B = A[:, 0].copy(), B[:, 0].copy()
    _compose_scan(heads_A, heads_B)           # U at every block head
    entering = np.append(heads_A[1:], -np.inf)  # U at the next block's head
    out = np.maximum(A, np.minimum(B, entering[:, None])).ravel()
    return out[:n]
