"""The critical path ends at an atom whose value, with the path's polarity, is the
formula's robustness; and it names the sample that sets it."""

import numpy as np
import pytest

from stlplan import Trace, parse_formula, robustness
from stlplan.logic import ast
from stlplan.logic.explain import explain

FORMULAS = [
    "G[0,4] x >= 0",
    "F[0,4] x >= 2",
    "G[0,3] (x >= 0.5 -> F[0,2] y <= -1)",
    "x >= 0 U[1,4] y >= 0.5",
    "!(x >= 0 U y >= 0.5)",
    "x >= 1 R[0,3] y <= 0",
    "F G[0,2] x >= -0.5",
    "X x >= 0 <-> y <= 0",
]


@pytest.mark.parametrize("text", FORMULAS)
@pytest.mark.parametrize("seed", range(20))
def test_critical_atom_attains_the_robustness(text, seed):
    rng = np.random.default_rng(seed)
    trace = Trace.from_arrays(dt=1, x=rng.normal(size=12).round(1), y=rng.normal(size=12).round(1))
    f = parse_formula(text)
    path = explain(f, trace)
    negations = sum(isinstance(step.formula, ast.Not) for step in path)
    assert isinstance(path[-1].formula, ast.ATOMS)
    assert (-1) ** negations * path[-1].value == pytest.approx(robustness(f, trace))
    assert path[0].value == pytest.approx(robustness(f, trace))


def test_names_the_violating_sample():
    trace = Trace.from_arrays(dt=0.5, x=[1, 1, -2, 1, 1])
    path = explain(parse_formula("G[0,2] x >= 0"), trace)
    assert path[-1].sample == 2 and path[-1].time == 1.0 and path[-1].value == -2
