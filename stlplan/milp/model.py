"""One solver-independent sparse MILP: min c.x + sum_j q_j x_j^2 s.t.
row_lo <= A x <= row_hi, lb <= x <= ub, x_j integer where ``integer[j]`` (q >= 0,
diagonal: a convex quadratic objective such as quadratic effort; zero for a MILP), and
special ordered sets of type 1 (``sos1``: in each, at most one variable is nonzero),
and branching priorities (a hint for solvers that take one; SCIP does).

``ModelBuilder`` collects variables and rows in vectorised blocks (numpy index
arrays, never one Python call per coefficient) and freezes them into a
``MilpModel`` whose matrix is a scipy CSC matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike
import scipy.sparse as sp


@dataclass(frozen=True, eq=False)
class MilpModel:
    c: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    integer: np.ndarray
    A: sp.csc_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    q: np.ndarray
    #: SOS1 sets, each an index array in its order (the weights SCIP branches by). Every
    #: set here is of [0, 1] variables summing to 1, so the binaries of
    #: ``sos_as_binaries`` pose the same problem to a solver without SOS constraints.
    sos1: tuple[np.ndarray, ...] = ()
    #: per column: the solver branches on higher priorities first (0: no preference)
    priority: np.ndarray | None = None

    def sos_as_binaries(self) -> MilpModel:
        """The same problem with each SOS1 member an integer variable and no SOS1."""
        if not self.sos1:
            return self
        integer = self.integer.copy()
        integer[np.concatenate(self.sos1)] = True
        return replace(self, integer=integer, sos1=())

    @property
    def num_vars(self) -> int:
        return len(self.c)

    @property
    def num_rows(self) -> int:
        return self.A.shape[0]

    @property
    def num_binaries(self) -> int:
        return int(np.count_nonzero(self.integer))


class ModelBuilder:
    def __init__(self) -> None:
        self._lb: list[np.ndarray] = []
        self._ub: list[np.ndarray] = []
        self._int: list[np.ndarray] = []
        self._n = 0
        self._rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._lo: list[np.ndarray] = []
        self._hi: list[np.ndarray] = []
        self._m = 0
        self._cost: list[tuple[np.ndarray, np.ndarray]] = []
        self._quad: list[tuple[np.ndarray, np.ndarray]] = []
        self._sos1: list[np.ndarray] = []
        self._priority: list[tuple[np.ndarray, np.ndarray]] = []

    def add_vars(self, shape: int | tuple[int, ...], lb=-np.inf, ub=np.inf,
                 binary: bool = False) -> np.ndarray:
        """New variables (an index array of ``shape``); binaries get bounds [0, 1]."""
        count = int(np.prod(shape))
        if binary:
            lb, ub = 0.0, 1.0
        idx = np.arange(self._n, self._n + count).reshape(shape)
        self._lb.append(np.broadcast_to(np.asarray(lb, float), (count,)).copy())
        self._ub.append(np.broadcast_to(np.asarray(ub, float), (count,)).copy())
        self._int.append(np.full(count, binary))
        self._n += count
        return idx

    def add_rows(self, cols: ArrayLike, vals: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> None:
        """Rows ``lo[i] <= sum_k vals[i, k] * x[cols[i, k]] <= hi[i]``, one per row of the
        (rows, k) arrays ``cols``/``vals`` (vals broadcast against cols; lo/hi against
        the rows)."""
        col = np.atleast_2d(np.asarray(cols))
        val = np.broadcast_to(np.asarray(vals, float), col.shape)
        r = col.shape[0]
        if r == 0:
            return
        rows = np.repeat(np.arange(self._m, self._m + r), col.shape[1])
        self._rows.append((rows, col.ravel(), val.ravel()))
        self._lo.append(np.broadcast_to(np.asarray(lo, float), (r,)).copy())
        self._hi.append(np.broadcast_to(np.asarray(hi, float), (r,)).copy())
        self._m += r

    def add_cost(self, idx: np.ndarray, weight) -> None:
        """Add ``weight * x[idx]`` to the objective (to be minimised)."""
        idx = np.ravel(idx)
        self._cost.append((idx, np.broadcast_to(np.asarray(weight, float), idx.shape)))

    def add_quad_cost(self, idx: np.ndarray, weight) -> None:
        """Add ``weight * x[idx]**2`` to the objective (weight >= 0)."""
        idx = np.ravel(idx)
        self._quad.append((idx, np.broadcast_to(np.asarray(weight, float), idx.shape)))

    def add_sos1(self, idx: np.ndarray) -> None:
        """Declare ``idx`` (in [0, 1], their sum fixed to 1 by a row of the caller) an SOS1
        set: at most one nonzero, so exactly one is 1."""
        self._sos1.append(np.ravel(idx).copy())

    def branch_first(self, idx: np.ndarray, priority) -> None:
        """Ask the solver to branch on ``idx`` by ``priority`` (broadcast; higher first)."""
        self._priority.append((np.ravel(idx), np.broadcast_to(priority, idx.shape).ravel()))

    def build(self) -> MilpModel:
        c, q = np.zeros(self._n), np.zeros(self._n)
        priority = None
        if self._priority:
            priority = np.zeros(self._n, int)
            for idx, p in self._priority:
                priority[idx] = p
        for idx, w in self._cost:
            np.add.at(c, idx, w)
        for idx, w in self._quad:
            np.add.at(q, idx, w)
        if self._rows:
            r = np.concatenate([b[0] for b in self._rows])
            k = np.concatenate([b[1] for b in self._rows])
            v = np.concatenate([b[2] for b in self._rows])
            A = sp.csc_matrix((v, (r, k)), shape=(self._m, self._n))
            lo, hi = np.concatenate(self._lo), np.concatenate(self._hi)
        else:
            A, lo, hi = sp.csc_matrix((0, self._n)), np.zeros(0), np.zeros(0)
        A.sum_duplicates()
        return MilpModel(c, np.concatenate(self._lb), np.concatenate(self._ub),
                         np.concatenate(self._int), A, lo, hi, q, tuple(self._sos1), priority)
