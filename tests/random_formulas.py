"""Random formulas over box regions and linear predicates, as tuples, for the audits'
differential tests (tests/milp/test_audit_milp.py, tests/smooth/test_audit_smooth.py).

A formula is ("in", A), ("notin", A), ("lin", axis, sign, c), ("and"|"or", f, g),
("not", f), ("F"|"G", a, b, f) or ("U"|"R", a, b, f, g), bounds in steps.
"""

from __future__ import annotations

from shapely.geometry import Point


def signed(shape, p) -> float:
    d = shape.exterior.distance(Point(p))
    return d if shape.contains(Point(p)) else -d


def text(f) -> str:
    match f:
        case ("in", n):
            return f"in({n})"
        case ("notin", n):
            return f"!in({n})"
        case ("lin", i, s, c):
            return f"r.{'xy'[i]} {'>=' if s > 0 else '<='} {c:g}"
        case ("and" | "or" as op, a, b):
            return f"({text(a)} {'&' if op == 'and' else '|'} {text(b)})"
        case ("not", a):
            return f"!({text(a)})"
        case ("F" | "G" as op, a, b, c):
            return f"{op}[{a},{b}] ({text(c)})"
        case ("U" | "R" as op, a, b, p, q):
            return f"(({text(p)}) {op}[{a},{b}] ({text(q)}))"
    raise AssertionError(f)


def random_formula(rng, names, budget: int, depth: int):
    if depth == 0 or budget <= 0 or rng.random() < 0.25:
        r = rng.random()
        if r < 0.45:
            return ("in", str(rng.choice(names)))
        if r < 0.75:
            return ("notin", str(rng.choice(names)))
        return ("lin", int(rng.integers(0, 2)), int(rng.choice([1, -1])),
                round(float(rng.uniform(1, 9)), 1))
    op = str(rng.choice(["F", "G", "U", "R", "and", "or", "not"],
                        p=[.25, .2, .12, .08, .15, .12, .08]))
    if op in ("and", "or"):
        return (op, random_formula(rng, names, budget, depth - 1),
                random_formula(rng, names, budget, depth - 1))
    if op == "not":
        return ("not", random_formula(rng, names, budget, depth - 1))
    a = int(rng.integers(0, max(1, budget)))
    b = int(rng.integers(a, budget + 1))
    if op in ("F", "G"):
        return (op, a, b, random_formula(rng, names, budget - b, depth - 1))
    return (op, a, b, random_formula(rng, names, budget - b, depth - 1),
            random_formula(rng, names, budget - b, depth - 1))
