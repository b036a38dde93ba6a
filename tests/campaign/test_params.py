"""Mission parameters: `param NAME = VALUE` declarations, `$NAME` in number positions,
overrides from the Python API and `--set` on the command line."""

from __future__ import annotations

import argparse
import random

import pytest

from stlplan.errors import SpecError, StlplanError
from stlplan.mission.fingerprint import fingerprint
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.mission.overrides import overrides, parse_assignment
from stlplan.mission.printer import mission_text

TEMPLATE = """\
mission m
time step {dt} horizon {T}
workspace box(-{w}, {w}, -{w}, {w})
region goal = box({gx}, {gx2}, -1, 1)
obstacle wall = circle(({ox}, 2), {r})
agent a : double_integrator {{
  start x = {x0}, y = 0, vx = 0, vy = 0
  input |ax| <= {u}, |ay| <= {u}
}}
require F in(goal) & G !in(wall)
"""
NAMES = ("dt", "T", "w", "gx", "gx2", "ox", "r", "x0", "u")
DEFAULTS = {"dt": 0.5, "T": 10, "w": 6, "gx": 2, "gx2": 3, "ox": -1, "r": 0.5, "x0": -1,
            "u": 1}


def with_params() -> str:
    """The template with every number a parameter (negative uses as -$NAME)."""
    decls = "".join(f"param {n} = {DEFAULTS[n]}\n" for n in NAMES)
    return decls + TEMPLATE.format(**{n: f"${n}" for n in NAMES})


def test_parameters_equal_literal_numbers_randomised():
    """Oracle: the mission with literal numbers written in. The two must print and
    fingerprint the same for random values."""
    rng = random.Random(19)
    text = with_params()
    for _ in range(25):
        v = {"dt": rng.choice([0.5, 1.0]), "T": rng.choice([10, 12, 20]),
             "w": rng.uniform(5, 9), "gx": rng.uniform(0, 2), "ox": rng.uniform(-3, -1),
             "r": rng.uniform(0.1, 1), "x0": rng.uniform(-4, -2), "u": rng.uniform(0.2, 2)}
        v["gx2"] = v["gx"] + rng.uniform(0.5, 2)
        chosen = dict(rng.sample(sorted(v.items()), rng.randint(0, len(v))))
        if "gx" in chosen or "gx2" in chosen:            # keep the box's corners ordered
            chosen.update(gx=v["gx"], gx2=v["gx2"])
        expected = loads_mission(TEMPLATE.format(**{**DEFAULTS, **chosen}), "lit.stl")
        got = loads_mission(text, "p.stl", overrides=chosen)
        assert mission_text(got) == mission_text(expected)
        assert fingerprint(got) == fingerprint(expected)
        assert got.params == {**DEFAULTS, **{k: float(x) for k, x in chosen.items()}}


def test_defaults_negatives_and_infinity(tmp_path):
    m = loads_mission("param lo = -2\nparam hi = inf\n" + TEMPLATE.format(**{
        **DEFAULTS, "x0": "$lo"}).replace("|ax| <= 1", "-$hi <= ax <= $hi"), "m.stl")
    assert m.agents[0].start["x"] == -2.0
    assert m.params == {"lo": -2.0, "hi": float("inf")}


@pytest.mark.parametrize("text, line, col, words", [
    ("param T = 10\n" + TEMPLATE.format(**{**DEFAULTS, "T": "$horizon"}), 3, 24,
     ["no parameter 'horizon'", "declares: T"]),
    ("param a = 1\nparam a = 2\n" + TEMPLATE.format(**DEFAULTS), 2, 7,
     ["declared twice", "line 1"]),
    ("param a = 1\nparam b = $a\n" + TEMPLATE.format(**DEFAULTS), 2, 7,
     ["must be a number"]),
    (TEMPLATE.format(**{**DEFAULTS, "u": "$u"}), 8, 18, ["declares no parameters"]),
])
def test_bad_parameters_are_located(text, line, col, words):
    with pytest.raises(SpecError) as err:
        loads_mission(text, "bad.stl")
    assert (err.value.loc.line, err.value.loc.column) == (line, col), str(err.value)
    for w in words:
        assert w in str(err.value)


def test_unknown_override_names_the_declared_parameters():
    with pytest.raises(StlplanError, match=r"'horizon'.*declares: T, gx"):
        loads_mission("param T = 10\nparam gx = 2\n" + TEMPLATE.format(
            **{**DEFAULTS, "T": "$T", "gx": "$gx"}), "m.stl", overrides={"horizon": 3})


def test_cli_set_overrides_and_rejects(tmp_path, capsys):
    from stlplan.cli import main
    spec = tmp_path / "m.stl"
    spec.write_text("param T = 10\n" + TEMPLATE.format(**{**DEFAULTS, "T": "$T"}))
    assert main(["fmt", str(spec), "--set", "T=14"]) == 0
    assert "horizon 14" in capsys.readouterr().out
    assert load_mission(spec, {"T": 14}).horizon == 14
    assert main(["check", str(spec), "--set", "Q=3"]) == 2
    err = capsys.readouterr().err
    assert "declares: T" in err and "Traceback" not in err
    for command in (["plan", str(spec)], ["run", str(spec)], ["coordinate", str(spec)],
                    ["verify", "p.json", "--spec", str(spec)], ["track", "p.json"]):
        assert main([*command, "--set", "T=2", "--help"]) == 0     # every loader takes it
        assert "--set NAME=VALUE" in capsys.readouterr().out


def test_set_values_are_checked():
    for bad, words in (("T", "NAME=VALUE"), ("T=x", "must be a number"), ("1a=3", "NAME=VALUE"),
                       ("T=nan", "finite")):
        with pytest.raises(argparse.ArgumentTypeError, match=words):
            parse_assignment(bad)
    args = argparse.Namespace(set=[("T", 4.0), ("T", 5.0)])
    with pytest.raises(StlplanError, match="given twice"):
        overrides(args)
    assert overrides(argparse.Namespace(set=[("T", 4.0), ("u", 2.0)])) == {"T": 4.0, "u": 2.0}


# -- parameters inside `require` formulas -------------------------------------------

FORMULA_TEMPLATE = """\
mission f
time step 1 horizon 12
workspace box(-5, 5, -5, 5)
region goal = box(2, 4, -1, 1)
agent r1 : single_integrator {{
  start (0, 0)
  input |vx| <= 1, |vy| <= 1
}}
agent r2 : single_integrator {{
  start (0, 1)
  input |vx| <= 1, |vy| <= 1
}}
require reach: F[0, {T}] in(r1, goal - {m})
require keep: G (r1.x <= {xmax}) & G (r2.x >= -{xmax}) & G ({k} * r1.y - r2.y <= {c})
require meet: F[{a}, {b}] dist(r1, r2) <= {d}
minimize effort
"""
FORMULA_NAMES = ("T", "m", "xmax", "k", "c", "a", "b", "d")


def _formula_values(rng: random.Random) -> dict[str, float]:
    a = rng.randint(0, 4)
    return {"T": rng.randint(4, 10), "m": round(rng.uniform(-0.3, 0.4), 3),
            "xmax": round(rng.uniform(3, 5), 3), "k": round(rng.uniform(-2, 2), 3),
            "c": round(rng.uniform(1, 4), 3), "a": a, "b": a + rng.randint(0, 6),
            "d": round(rng.uniform(0.5, 2), 3)}


def _literal(values: dict[str, float]) -> str:
    """The template with the numbers written in (a negative buffer as `+ 0.3`)."""
    v = {n: f"{x:g}" for n, x in values.items()}
    text = FORMULA_TEMPLATE.format(**{**v, "m": f"{abs(values['m']):g}"})
    return text.replace("goal - ", "goal + ") if values["m"] < 0 else text


def _with_formula_params(defaults: dict[str, float]) -> str:
    decls = "".join(f"param {n} = {defaults[n]:g}\n" for n in FORMULA_NAMES)
    return decls + FORMULA_TEMPLATE.format(**{n: f"${n}" for n in FORMULA_NAMES})


def test_formula_parameters_equal_literal_numbers_randomised():
    """Oracle: the mission with the numbers written in: the same formula AST (nodes
    compare by structure), the same printed mission and fingerprint, for random values
    given as defaults or as overrides."""
    rng = random.Random(1919)
    for _ in range(30):
        defaults, chosen = _formula_values(rng), _formula_values(rng)
        chosen = dict(rng.sample(sorted(chosen.items()), rng.randint(0, len(chosen))))
        if "a" in chosen or "b" in chosen:            # keep the interval ordered
            chosen.update(a=min(chosen.get("a", defaults["a"]), chosen.get("b", 99)),
                          b=max(chosen.get("b", defaults["b"]), chosen.get("a", -1)))
        merged = {**defaults, **chosen}
        expected = loads_mission(_literal(merged), "lit.stl")
        got = loads_mission(_with_formula_params(defaults), "p.stl", overrides=chosen)
        assert got.formula == expected.formula
        assert [r.formula for r in got.requirements] == \
            [r.formula for r in expected.requirements]
        assert mission_text(got) == mission_text(expected)
        assert fingerprint(got) == fingerprint(expected)


def test_formula_parameters_plan_like_literal_numbers():
    """The same plan robustness (and monitor verdict) as the literal mission, planned
    by the MILP planner, for a few random values."""
    from stlplan.backends import plan
    rng = random.Random(7)
    for _ in range(2):
        values = _formula_values(rng)
        values.update(T=rng.randint(6, 10), m=0.1, a=8, b=10, d=1.5)    # feasible
        p_lit = plan(loads_mission(_literal(values), "lit.stl"))
        p_par = plan(loads_mission(_with_formula_params(_formula_values(rng)), "p.stl",
                                   overrides=values))
        assert p_lit.status == p_par.status
        assert p_par.robustness == p_lit.robustness and p_par.satisfied == p_lit.satisfied


def _formula_error(overrides=None, text=None) -> SpecError:
    with pytest.raises(SpecError) as err:
        loads_mission(text or _with_formula_params(_formula_values(random.Random(0))),
                      "f.stl", overrides=overrides)
    return err.value


def test_formula_parameter_errors_are_located():
    line = 8 + FORMULA_TEMPLATE.splitlines().index(
        "require reach: F[0, {T}] in(r1, goal - {m})") + 1
    err = _formula_error({"T": -3})           # negative after substitution: at $T
    assert (err.loc.line, err.loc.column) == (line, 21) and "$T is -3" in str(err)
    err = _formula_error({"T": 2.5})          # not a multiple of dt: the interval
    assert err.loc.line == line and "not a multiple" in str(err) and "2.5" in str(err)
    err = _formula_error({"a": 5, "b": 3})
    assert err.loc.line == line + 2 and "empty interval [5, 3]" in str(err)
    text = _with_formula_params(_formula_values(random.Random(0))).replace("$xmax)", "$xmx)")
    err = _formula_error(text=text)
    assert err.loc.line == line + 1 and "no parameter 'xmx'" in str(err)
    assert "declares: T, a, b" in str(err)
    assert err.loc.column == text.splitlines()[line].index("$xmx") + 1
    text = "param c = inf\n" + _literal(_formula_values(random.Random(0))).replace(
        "- r2.y <= ", "- r2.y <= $c + ")
    err = _formula_error(text=text)
    assert "$c is inf" in str(err) and "must be finite" in str(err)
    text = "param w = inf\n" + _literal({**_formula_values(random.Random(0)), "m": 0.1}) \
        .replace("goal - 0.1", "goal - $w")
    err = _formula_error(text=text)
    assert "$w is inf" in str(err) and err.loc.line == line - 7       # one declaration
    assert text.splitlines()[err.loc.line - 1][err.loc.column - 1:].startswith("$w")


def test_formula_parameter_inf_is_an_unbounded_interval():
    """`param T = inf` in an upper bound: the unbounded operator (within the horizon),
    the same formula as `F[0, inf]` written in."""
    lit = _literal({**_formula_values(random.Random(3)), "m": 0.1})
    with_t = loads_mission("param T = inf\n" + lit.replace("F[0, ", "F[0, $T] r1.x >= 1 | F[0, ",
                                                               1), "f.stl")
    written = loads_mission(lit.replace("F[0, ", "F[0, inf] r1.x >= 1 | F[0, ", 1), "f.stl")
    assert with_t.formula == written.formula
    assert with_t.requirements[0].formula.args[0].interval.hi == float("inf")


def test_formula_alone_refuses_parameters():
    from stlplan.logic.parser import parse_formula
    with pytest.raises(SpecError, match=r"parameters are declared in mission files") as err:
        parse_formula("F[0, $T] x >= 1")
    assert (err.value.loc.line, err.value.loc.column) == (1, 6)
    assert parse_formula("F[0, $T] x >= -$c", params={"T": 3, "c": 2}) == \
        parse_formula("F[0, 3] x >= -2")


def test_cli_set_reaches_formula_parameters(tmp_path, capsys):
    from stlplan.cli import main
    spec = tmp_path / "f.stl"
    spec.write_text(_with_formula_params({**_formula_values(random.Random(0)), "T": 6}))
    assert main(["fmt", str(spec), "--set", "T=9", "--set", "xmax=4.25"]) == 0
    out = capsys.readouterr().out
    assert "F[0, 9] in(r1, goal" in out and "r1.x <= 4.25" in out
    assert main(["check", str(spec), "--set", "T=-1"]) == 2
    err = capsys.readouterr().err
    assert "f.stl:" in err and "$T is -1" in err and "^" in err and "Traceback" not in err
    assert main(["fmt", "--formula", "G (x <= $xmax)"]) == 2
    err = capsys.readouterr().err
    assert "parameters are declared in mission files" in err and "Traceback" not in err
