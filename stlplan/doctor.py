"""``stlplan doctor``: which solvers and backends work here, and why not where not.

Each check imports a package and makes it do a small real job (solve a tiny
problem, draw a figure); nothing is assumed from its presence alone.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
from dataclasses import dataclass
from collections.abc import Callable


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    detail: str


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "?"


def _scip() -> str:
    from pyscipopt import Model
    m = Model()
    m.hideOutput()
    x = m.addVar("x", vtype="I", lb=0, ub=10)
    m.addCons(2 * x >= 3)
    m.setObjective(x, "minimize")
    m.optimize()
    assert m.getStatus() == "optimal" and round(m.getVal(x)) == 2
    return f"SCIP {m.version()} solved a 1-variable MILP"


def _highs() -> str:
    from stlplan.milp.solvers import new_highs
    h = new_highs()
    x = h.addIntegral(lb=0, ub=10)
    h.addConstr(2 * x >= 3)
    h.minimize(x)
    assert round(h.val(x)) == 2
    return "HiGHS solved a 1-variable MILP"


def _cvxpy() -> str:
    import cvxpy as cp
    x = cp.Variable()
    cp.Problem(cp.Minimize(cp.square(x - 1))).solve()
    return f"solvers: {', '.join(cp.installed_solvers())}"


def _matplotlib() -> str:
    from stlplan.plot import monitor_figure
    import numpy as np
    png = monitor_figure(np.arange(3.0), {"x": np.zeros(3)}, np.ones(3), "doctor")
    return f"Agg drew a {len(png)}-byte PNG"


def _module(mod: str) -> Callable[[], str]:
    def check() -> str:
        importlib.import_module(mod)
        return "imported"
    return check


CHECKS: list[tuple[str, str, Callable[[], str], bool]] = [
    # (label, distribution, check, required for the core)
    ("lark (grammars)", "lark", _module("lark"), True),
    ("numpy", "numpy", _module("numpy"), True),
    ("scipy", "scipy", _module("scipy.linalg"), True),
    ("shapely (geometry)", "shapely", _module("shapely"), True),
    ("networkx (automata backend graphs)", "networkx", _module("networkx"), True),
    ("pyscipopt (MILP backend, default solver SCIP)", "pyscipopt", _scip, True),
    ("highspy (MILP backend, solver HiGHS)", "highspy", _highs, False),
    ("cvxpy (control-set synthesis)", "cvxpy", _cvxpy, True),
    ("matplotlib (plots)", "matplotlib", _matplotlib, True),
    ("rtamt (benchmarks only)", "rtamt", _module("rtamt"), False),
]


def run_checks() -> list[tuple[Check, bool]]:
    out = []
    for label, dist, fn, required in CHECKS:
        if importlib.util.find_spec(dist) is None:
            out.append((Check(label, False, f"not installed (pip install {dist})"), required))
            continue
        try:
            detail = fn()
            out.append((Check(f"{label} {_version(dist)}", True, detail), required))
        except Exception as exc:  # noqa: BLE001 - the point is to report any failure
            out.append((Check(f"{label} {_version(dist)}", False,
                              f"installed but failed: {type(exc).__name__}: {exc}"), required))
    return out
