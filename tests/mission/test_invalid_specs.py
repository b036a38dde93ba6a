"""Every file in specs/invalid/ is a mission with exactly one mistake, run through the
real ``stlplan check``: exit 2, the expected message, ``file:line:col: error:`` at the
offending statement, the source line quoted with a caret under that column, and no
traceback. Every valid spec in specs/*.stl passes ``stlplan check``.

Header of an invalid spec (comments, so the file is otherwise a mission):

    # expect: <a substring of the error message>
    # xfail: BUG: ...            (optional: a known bug, marks the case strict-xfail)
    # line: <line of the offending statement>
"""

from __future__ import annotations

import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from stlplan.errors import SpecError, SpecSyntaxError, StlplanError
from stlplan.mission.loader import load_mission, loads_mission

REPO = Path(__file__).resolve().parents[2]
INVALID = sorted((REPO / "specs" / "invalid").glob("*.stl"))
VALID = sorted((REPO / "specs").glob("*.stl"))
HEADER = re.compile(r"#\s*(expect|xfail|line):\s*(.*?)\s*$")


def header(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = HEADER.match(line)
        if not m:
            break
        out[m.group(1)] = m.group(2)
    return out


def _params(paths):
    for p in paths:
        h = header(p)
        marks = [pytest.mark.xfail(strict=True, reason=h["xfail"])] if "xfail" in h else []
        yield pytest.param(p, id=p.stem, marks=marks)


@pytest.fixture(scope="module")
def check_results(stlplan_cli):
    """``stlplan check`` of every spec, run two at a time (the subprocesses dominate)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {p: pool.submit(stlplan_cli, "check", p) for p in INVALID + VALID}
        return {p: f.result() for p, f in futures.items()}


def test_there_are_specs_to_check():
    assert len(INVALID) >= 25
    assert VALID and all(p.parent.name == "specs" for p in VALID)


@pytest.mark.parametrize("path", INVALID, ids=[p.stem for p in INVALID])
def test_invalid_spec_has_a_header(path):
    h = header(path)
    assert h.get("expect"), f"{path.name}: first line must be `# expect: <message substring>`"
    assert h.get("line", "").isdigit(), f"{path.name}: header needs `# line: N`"
    assert path.read_text(encoding="utf-8").startswith("# expect: ")


@pytest.mark.parametrize("path", list(_params(INVALID)))
def test_invalid_spec_is_rejected_by_the_cli(path, check_results):
    h = header(path)
    line = int(h["line"])
    r = check_results[path]
    assert "Traceback" not in r.stdout + r.stderr
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""
    assert h["expect"] in r.stderr, r.stderr
    m = re.search(re.escape(str(path)) + r":(\d+):(\d+): error: ", r.stderr)
    assert m, f"no `{path}:LINE:COL: error:` in\n{r.stderr}"
    assert int(m.group(1)) == line, r.stderr
    col = int(m.group(2))
    # the quoted source line is the offending one, with the caret under the column
    after = r.stderr[m.end():].splitlines()
    quoted, carets = after[1], after[2]
    source = path.read_text(encoding="utf-8").splitlines()[line - 1]
    assert quoted == "    " + source
    assert re.fullmatch(r" *\^+", carets), carets
    assert carets.index("^") == 4 + col - 1


@pytest.mark.parametrize("path", list(_params(INVALID)))
def test_invalid_spec_raises_a_located_spec_error(path):
    """The same through the Python API: a typed error whose Loc is the offending line."""
    h = header(path)
    with pytest.raises(StlplanError) as info:
        load_mission(path)
    assert isinstance(info.value, (SpecError, SpecSyntaxError))
    assert h["expect"] in info.value.message
    assert info.value.loc is not None and info.value.loc.line == int(h["line"])
    assert info.value.loc.file == str(path)


@pytest.mark.parametrize("path", VALID, ids=[p.stem for p in VALID])
def test_valid_spec_passes_check(path, check_results):
    r = check_results[path]
    assert r.returncode == 0, r.stderr
    assert f"({path}): valid" in r.stdout
    assert "Traceback" not in r.stdout + r.stderr


# ------------------------------------------------------- messages beyond one file each

BASE = (REPO / "specs" / "invalid" / "undefined_region.stl").read_text(encoding="utf-8")


def _error(text: str) -> StlplanError:
    with pytest.raises(StlplanError) as info:
        loads_mission(text, "m.stl")
    return info.value


HINT_CASES = [
    ("region A = box(1, 3, 7, 9)", "region A box(1, 3, 7, 9)",
     "a region is written `region NAME = box(xmin, xmax, ymin, ymax)`"),
    ("workspace box(0, 10, 0, 10)", "workspace box(0, 10, 0)",
     "a box takes four numbers: box(xmin, xmax, ymin, ymax)"),
    ("time step 0.5 horizon 10", "time 0.5 10", "`time` takes `step DT horizon T`"),
    ("agent quad : quadrotor_hover", "agent quad quadrotor_hover",
     "an agent is written `agent NAME : MODEL(...) { ... }`"),
]


@pytest.mark.parametrize("good, bad, hint", HINT_CASES, ids=["region", "box", "time", "agent"])
def test_syntax_hint_for_a_mistake_in_the_first_statement(good, bad, hint):
    line = next(ln for ln in BASE.splitlines() if ln.startswith(good))
    e = _error(line.replace(good, bad) + "\n")
    assert isinstance(e, SpecSyntaxError)
    assert e.hint == hint


@pytest.mark.parametrize("good, bad, hint", HINT_CASES, ids=["region", "box", "time", "agent"])
def test_syntax_hint_for_a_mistake_after_other_statements(good, bad, hint):
    assert good in BASE
    e = _error(BASE.replace(good, bad, 1))
    assert isinstance(e, SpecSyntaxError)
    assert e.hint == hint


def test_horizon_not_multiple_of_dt_names_the_horizon():
    e = _error(BASE.replace("in(Z)", "in(A)").replace("horizon 10", "horizon 10.25"))
    assert "horizon 10.25 is not a multiple of the time step dt = 0.5" in e.message


def test_second_objective_names_the_keyword_written():
    e = _error(BASE.replace("in(Z)", "in(A)") + "maximize robustness\n")
    assert e.loc.line == BASE.count("\n") + 1
    assert "minimize" in e.message or "maximize" in e.message


_LINE = int(header(REPO / "specs" / "invalid" / "undefined_region.stl")["line"])


@pytest.mark.parametrize("text, line", [
    pytest.param(BASE.replace("\n", "\r\n"), _LINE, id="crlf"),
    pytest.param(BASE.replace("require visit", "\t require visit"), _LINE, id="tab-indented"),
    pytest.param("# comment \u2028 with a line separator\n" + BASE, _LINE + 1, id="u2028"),
    pytest.param("# comment \x0c with a form feed\n" + BASE, _LINE + 1, id="form-feed"),
])
def test_excerpt_quotes_the_offending_line(text, line):
    """A comment may hold any character; the quoted line must still be the bad one."""
    e = _error(text)
    assert e.loc.line == line
    quoted, carets = e.loc.excerpt().splitlines()
    assert quoted.strip() == "require visit: F G[0,2] in(Z)"
    k = quoted.index("in(Z)")
    # the caret sits under in(Z) however the line is displayed: tabs are kept as tabs
    assert carets[:k] == "".join("\t" if c == "\t" else " " for c in quoted[:k])
    assert carets[k:] == "^" * len("in(Z)")


def test_huge_interval_bound_is_a_spec_error():
    e = _error(BASE.replace("in(Z)", "in(A)").replace("F G[0,2]", "F[0, 1e308]"))
    assert isinstance(e, SpecError)
    assert "interval bound" in e.message and "time steps" in e.message


def test_cli_missing_file_is_usage_error(stlplan_cli, tmp_path):
    r = stlplan_cli("check", tmp_path / "nope.stl")
    assert r.returncode == 2
    assert "no such mission file" in r.stderr and "Traceback" not in r.stderr



def test_utf8_bom_is_accepted(tmp_path):
    valid = BASE.replace("in(Z)", "in(A)")
    spec = tmp_path / "bom.stl"
    spec.write_bytes(b"\xef\xbb\xbf" + valid.encode("utf-8"))
    assert load_mission(spec).name == "undefined_region"


@pytest.mark.parametrize("bad, leaked", [
    ("require visit: F G[0,2] in(A)\n$", "sense"),
    ("require visit: F inf * quad.x >= 1", "formula__"),
])
def test_syntax_error_lists_words_a_user_can_type(bad, leaked):
    e = _error(BASE.replace("require visit: F G[0,2] in(Z)", bad))
    assert isinstance(e, SpecSyntaxError)
    assert leaked not in e.message
