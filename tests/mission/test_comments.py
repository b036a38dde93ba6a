"""``stlplan fmt`` keeps the comments (stlplan.mission.comments): on every shipped spec,
every comment of the source appears in the output (moved with its statement), and the
output loads to the same mission as the comment-free canonical text."""

from __future__ import annotations

import random
from dataclasses import replace
from pathlib import Path

import pytest

from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.mission.comments import keep_comments
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.mission.printer import mission_text

SPECS = sorted(p for p in (Path(__file__).resolve().parents[2] / "specs").rglob("*.stl")
               if "invalid" not in p.parts)


def comments_of(text: str) -> list[str]:
    """Every ``#`` comment of ``text``, independently of the module: a naive scan."""
    return [line[line.index("#"):].rstrip() for line in text.splitlines() if "#" in line]


def loadable(path: Path) -> bool:
    try:
        load_mission(path)
    except StlplanError:
        return False
    return True


@pytest.mark.parametrize("path", [p for p in SPECS if loadable(p)], ids=lambda p: p.name)
def test_every_comment_is_kept_and_the_mission_is_unchanged(path):
    source = path.read_text()
    m = load_mission(path)
    out = keep_comments(source, mission_text(m))
    assert sorted(comments_of(out)) == sorted(comments_of(source))   # fmt may reorder
    again = loads_mission(out, "fmt.stl")
    assert replace(again, source=None) == replace(loads_mission(mission_text(m), "c.stl"),
                                                  source=None)


def test_random_comments_inserted_between_statements_survive():
    """Comments of random text put above random statements and at line ends of a seed
    spec (the naive scan's count is the oracle)."""
    rnd = random.Random(5)
    base = (Path(__file__).resolve().parents[2] / "specs" / "rooms.stl").read_text()
    for _ in range(20):
        lines = []
        for line in base.splitlines():
            if rnd.random() < 0.3 and not line.startswith(" "):
                lines.append(f"# above {rnd.randrange(1000)}")
            if rnd.random() < 0.2 and line.strip() and "#" not in line:
                line += f"  # end {rnd.randrange(1000)}"
            lines.append(line)
        text = "\n".join(lines) + "\n"
        m = loads_mission(text, "r.stl")
        out = keep_comments(text, mission_text(m))
        assert comments_of(out) == comments_of(text)
        assert replace(loads_mission(out, "o.stl"), source=None) == replace(
            loads_mission(mission_text(m), "c.stl"), source=None)


def test_fmt_prints_the_comments(capsys):
    spec = Path(__file__).resolve().parents[2] / "specs" / "formation_square.stl"
    assert main(["fmt", str(spec)]) == 0
    out = capsys.readouterr().out
    assert "# Seed 004 (Ren and Beard" in out and out.index("#") < out.index("mission ")
