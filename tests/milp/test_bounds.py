"""Robustness bounds of formulas (stlplan/milp/bounds.py): ``opposed_bound`` against
random points, and the interval bound it tightens."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.logic import ast
from stlplan.milp.bounds import opposed_bound

X, Y = ast.Var("x", "r"), ast.Var("y", "r")


def _robustness(p: ast.LinPred, pts: np.ndarray) -> np.ndarray:
    lhs = sum(c * pts[:, [X, Y].index(v)] for c, v in p.terms)
    return lhs - p.rhs if p.op in (">=", ">") else p.rhs - lhs


@pytest.mark.parametrize("seed", range(30))
def test_no_point_beats_the_opposed_bound(seed):
    rng = np.random.default_rng(seed)
    preds = []
    for _ in range(int(rng.integers(2, 6))):
        a = rng.choice([-2.0, -1.0, 1.0, 2.0], size=2)
        terms = tuple((float(c), v) for c, v in zip(a, (X, Y), strict=True))
        preds.append(ast.LinPred(terms, str(rng.choice([">=", "<="])), float(rng.normal())))
        if rng.random() < 0.6:                  # its opposite, written either way
            neg = tuple((-c, v) for c, v in terms)
            preds.append(ast.LinPred(neg, str(rng.choice([">=", "<="])), float(rng.normal()))
                         if rng.random() < 0.5 else ast.LinPred(
                             terms, "<=" if preds[-1].op == ">=" else ">=", float(rng.normal())))
    pts = rng.uniform(-20, 20, (20000, 2))
    best = np.min([_robustness(p, pts) for p in preds], axis=0).max()
    assert best <= opposed_bound(tuple(preds)) + 1e-9


def test_a_box_of_bounds_is_bounded_by_its_half_width():
    box = (ast.LinPred(((1.0, X),), ">=", 1.0), ast.LinPred(((1.0, X),), "<=", 4.0),
           ast.LinPred(((1.0, Y),), ">=", 2.0), ast.LinPred(((-1.0, Y),), ">=", -3.0))
    assert opposed_bound(box) == 0.5                # y in [2, 3]: the narrower side
    assert opposed_bound(box[:1] + box[2:3]) == np.inf     # no opposed pair
    slanted = (ast.LinPred(((1.0, X), (1.0, Y)), ">=", 1.0),
               ast.LinPred(((-1.0, X), (-1.0, Y)), ">=", -3.0))
    assert opposed_bound(slanted) == 1.0
