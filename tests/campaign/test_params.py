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
