"""Fuzzing the mission loader: whatever the bytes, ``load_mission`` returns a Mission or
raises a ``StlplanError`` (whose message can be printed), never anything else; what it
accepts prints to a canonical text that loads back to the same Mission. Every number of every
spec is also replaced in turn by 0, -1 and inf. A few mutants go through the real CLI:
exit 0 or 2, never a traceback.
"""

from __future__ import annotations

import random
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.mission.printer import mission_text

from .test_loader import RICH

REPO = Path(__file__).resolve().parents[2]
SEEDS = [p.read_text(encoding="utf-8") for p in sorted((REPO / "specs").glob("*.stl"))] + [RICH]
TOKEN = re.compile(r"\s+|#[^\n]*|[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\S")

# Words and symbols of grammars/*.lark, names the seeds declare, and numbers around the
# edge cases (zero, negative, not a multiple of 0.5, infinite). Magnitudes that overflow
# horizon / dt are covered by specs/invalid/time_step_overflow.stl.
POOL = """mission dialect STL MTL MITL time step horizon workspace region obstacle agent
require minimize maximize option box polygon circle moving closed during start input state
size in dist F G X U R not and or true false inf effort robustness backend cell A B C wall
cart door quad weight thrust M1 x y z quad.x ( ) [ ] { } , = : | & ! -> <-> < <= > >= + -
* . ≤ ∧ ◇ 0 1 -1 0.5 0.75 2 3 10 20 1e3 0.1 1e999""".split()
NUMBERS = "0 -0 1 -1 0.5 -0.5 0.3 0.75 2 7 10 25 100 inf -inf 1e999".split()
CHARS = "()[]{},=:;|&!-+*<>.#\"'\\ \t\n\r\x0b\x00é∧□\u2028\ufeff0123456789eE"


def tokens(text: str) -> list[str]:
    return TOKEN.findall(text)


NUMBER = re.compile(r"\d+(?:\.\d*)?(?:[eE][+-]?\d+)?$")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")
# Edits that keep the grammar (a number for a number, a name for a name) come up more
# often, so that the meaning checks behind the parser get their share of mutants.
KINDS = ["del_char", "ins_char", "rep_char", "del_tok", "ins_tok", "rep_tok", "dup_tok",
         "swap_tok", "del_line", "dup_line"] + ["rep_num"] * 5 + ["rep_name"] * 3


def mutate(text: str, rnd: random.Random, n: int) -> str:
    """``n`` random edits: characters, tokens or lines deleted, inserted, replaced,
    duplicated or swapped; numbers and names replaced by others of their kind."""
    for _ in range(n):
        kind = rnd.choice(KINDS)
        if kind in ("rep_num", "rep_name"):
            toks = tokens(text)
            pattern = NUMBER if kind == "rep_num" else NAME
            where = [i for i, tok in enumerate(toks) if pattern.match(tok)]
            if where:
                i = rnd.choice(where)
                if kind == "rep_num":
                    toks[i] = rnd.choice(NUMBERS)
                else:
                    toks[i] = rnd.choice([toks[j] for j in where] + POOL)
                text = "".join(toks)
        elif kind.endswith("char"):
            i = rnd.randrange(len(text) + 1)
            c = rnd.choice(CHARS)
            text = {"del_char": text[:i] + text[i + 1:], "ins_char": text[:i] + c + text[i:],
                    "rep_char": text[:i] + c + text[i + 1:]}[kind]
        elif kind.endswith("line"):
            lines = text.split("\n")
            i = rnd.randrange(len(lines))
            lines[i:i + 1] = [] if kind == "del_line" else [lines[i], lines[i]]
            text = "\n".join(lines)
        else:
            toks = tokens(text) or [""]
            i = rnd.randrange(len(toks))
            j = rnd.randrange(len(toks))
            if kind == "del_tok":
                del toks[i]
            elif kind == "ins_tok":
                toks.insert(i, " " + rnd.choice(POOL) + " ")
            elif kind == "rep_tok":
                toks[i] = rnd.choice(POOL) if not toks[i].isspace() else " "
            elif kind == "dup_tok":
                toks.insert(i, toks[i])
            else:
                toks[i], toks[j] = toks[j], toks[i]
            text = "".join(toks)
    return text


def check_load(path: Path) -> None:
    """The property: a Mission that round-trips, or a printable StlplanError."""
    try:
        m = load_mission(path)
    except StlplanError as exc:
        text = str(exc)  # formatting the message and its excerpt must not fail either
        assert text and "error" in text
        if exc.loc is not None:
            assert exc.loc.line >= 1 and exc.loc.column >= 1
        return
    check_round_trip(m)


def check_round_trip(m) -> None:
    """The canonical text is the mission with every `$NAME` filled in (README: `fmt
    --set`), so it declares no parameters; everything else round-trips."""
    text = mission_text(m)
    again = loads_mission(text, "canonical.stl")
    assert again.params == {}, text
    assert replace(again, source=None) == replace(m, source=None, params={}), text


FUZZ = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def fuzz_file(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "fuzz.stl"


def test_seeds_are_valid_and_the_mutator_mutates():
    for text in SEEDS:
        loads_mission(text)
        assert "".join(tokens(text)) == text
    rnd = random.Random(1)
    assert sum(mutate(SEEDS[0], rnd, 1) != SEEDS[0] for _ in range(50)) >= 40


@FUZZ
@given(data=st.binary(max_size=400))
def test_random_bytes(fuzz_file, data):
    fuzz_file.write_bytes(data)
    check_load(fuzz_file)


@FUZZ
@given(words=st.lists(st.sampled_from(POOL), max_size=60))
def test_random_token_soup(fuzz_file, words):
    fuzz_file.write_text(" ".join(words), encoding="utf-8")
    check_load(fuzz_file)


@FUZZ
@given(seed=st.sampled_from(range(len(SEEDS))), rnd=st.randoms(use_true_random=False),
       n=st.integers(1, 4))
def test_mutated_specs(fuzz_file, seed, rnd, n):
    fuzz_file.write_text(mutate(SEEDS[seed], rnd, n), encoding="utf-8")
    check_load(fuzz_file)


@FUZZ
@given(seed=st.sampled_from(range(len(SEEDS))), rnd=st.randoms(use_true_random=False),
       junk=st.text(max_size=8))
def test_mutated_specs_with_arbitrary_text_inserted(fuzz_file, seed, rnd, junk):
    text = SEEDS[seed]
    i = rnd.randrange(len(text) + 1)
    fuzz_file.write_text(text[:i] + junk + text[i:], encoding="utf-8", errors="surrogatepass")
    check_load(fuzz_file)


EDGE_NUMBERS = ("0", "-1", "inf")


@pytest.mark.parametrize("seed", range(len(SEEDS)))
def test_every_number_replaced_by_an_edge_value(seed):
    """Exhaustive where the random edits are thin: each number of each spec in turn
    becomes zero, negative or infinite (one edit, so the text still parses mostly and
    the meaning checks run)."""
    toks = tokens(SEEDS[seed])
    outcomes = set()
    for i, tok in enumerate(toks):
        if not NUMBER.match(tok):
            continue
        for value in EDGE_NUMBERS:
            text = "".join(toks[:i] + [value] + toks[i + 1:])
            try:
                m = loads_mission(text, "edge.stl")
            except StlplanError as exc:
                assert str(exc)
                outcomes.add(type(exc).__name__)
                continue
            outcomes.add("loaded")
            check_round_trip(m)
    assert "SpecError" in outcomes and "loaded" in outcomes


def test_mutants_through_the_cli(stlplan_cli, tmp_path):
    rnd = random.Random(20240607)
    paths = []
    for k in range(8):
        p = tmp_path / f"mutant{k}.stl"
        p.write_text(mutate(SEEDS[k % len(SEEDS)], rnd, 1 + k % 3), encoding="utf-8")
        paths.append(p)
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda p: stlplan_cli("check", p), paths))
    for p, r in zip(paths, results, strict=True):
        assert "Traceback" not in r.stdout + r.stderr, p.read_text()
        assert r.returncode in (0, 2), (p.read_text(), r.stderr)
        if r.returncode == 2:
            assert r.stderr.startswith("stlplan check: ") and "error: " in r.stderr
        else:
            assert "valid" in r.stdout
    # the sample is not all one kind: some mutants are rejected with a location
    assert any(r.returncode == 2 and f"{p}:" in r.stderr for p, r in
               zip(paths, results, strict=True))
