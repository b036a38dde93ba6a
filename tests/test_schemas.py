"""The one JSON layer (issue 20): every document stlplan writes validates against its
JSON Schema file (stlplan/schemas/), every ``"stlplan.X/N"`` schema name in the package
has a file, and corrupted documents (a required field removed, a value of the wrong
type, an unknown schema version) are refused by ``stlplan.io.read_json`` with a message
naming the file and the JSON path -- and by the CLI with exit 2.

The documents come from the shipped commands run on specs/ (module fixture, ~15 s).
The oracle for "is this value typed?" is a walk of the schema written here (``typed``),
not jsonschema's validator.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import random
import re

import pytest
from jsonschema import Draft202012Validator

from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.io import SCHEMA_DIR, json_path, load_schema, read_json, schema_file
from stlplan.results import SolverReport
from tests.conftest import REPO

REACH = REPO / "specs" / "verify" / "disturbed_reach.stl"
TEAM = """mission si
time step 1 horizon 10
workspace box(0, 10, 0, 10)
region A = circle((8, 8), 0.5)
region B = circle((8, 2), 0.5)
agent p : single_integrator { start (1, 8)  input |vx| <= 1.5, |vy| <= 1.5 }
agent q : single_integrator { start (2, 2)  input |vx| <= 1.5, |vy| <= 1.5 }
require F[6,8] G in(p, A) & F[6,8] G in(q, B)
require G dist(p, q) >= 1
minimize effort
network directed {
  edges p -> q
}
coordinate arrival simultaneous leader p
"""
ROW_MISSION = """mission reach
time step 1 horizon 4
workspace box(-5, 5, -5, 5)
region goal = box(2, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F in(goal)
"""
#: schema files no shipped command writes: shared definitions, the older plan version,
#: the user-written gain file
NOT_WRITTEN = {"common.json", "plan-1.json", "gain-1.json"}


def _run(argv: list) -> None:
    code = main([str(a) for a in argv])
    assert code in (0, 1, 3), (argv, code)          # a verdict, not a usage error or bug


@pytest.fixture(scope="module")
def documents(tmp_path_factory) -> dict[str, object]:
    """{schema name: path} of one document of each kind, written by the commands."""
    d = tmp_path_factory.mktemp("documents")
    plan = d / "plan.json"
    _run(["plan", REACH, "--quiet", "-o", plan])
    _run(["track", REACH, "--plan", plan, "--plant", "double_integrator", "--rate", "20", "-o",
          d / "exec.json"])
    _run(["verify", REACH, "--plan", plan, "--disturbance", "0.02", "-o", d / "verify.json"])
    (d / "trace.csv").write_text("time,x\n0,1\n1,2\n2,-1\n")
    _run(["monitor", "--formula", "F x >= 1.5", d / "trace.csv", "-o", d / "monitor.json"])
    _run(["falsify", REACH, "--plan", plan, "--disturbance", "0.01", "--budget", "2",
          "--optimizer", "lhs", "--batch", "2", "-o", d / "found.json"])
    (d / "team.stl").write_text(TEAM)
    _run(["coordinate", d / "team.stl", "-o", d / "coord.json"])
    _run(["falsify", d / "team.stl", "--disturbance", "0.05", "--budget", "2",
          "--optimizer", "lhs", "--batch", "2", "-o", d / "found_team.json"])
    _run(["formation", REPO / "specs" / "formation_line.stl", "--duration", "2", "-o",
          d / "formation.json"])
    _run(["follow", REPO / "specs" / "follow_parallel.stl", "--duration", "2", "-o",
          d / "follow.json"])
    _row(d)
    out = {}
    for path in d.glob("*.json"):
        out[json.loads(path.read_text())["schema"]] = path
    out["stlplan.campaign.row/1"] = d / "row.json"
    return out


def _row(d) -> None:
    """One campaign row (a plan job, run in this process) as Store.append writes it;
    read back through read_rows (which validates it), saved alone as row.json."""
    from stlplan.campaign.store import Store, job_key, read_rows
    from stlplan.campaign.sweep import job_row, run_job
    job = {"text": ROW_MISSION, "mission": "reach.stl", "params": {}, "command": "plan",
           "options": {"solver": "highs"}}
    (d / "reach.stl").write_text(ROW_MISSION)
    store = Store(d / "campaign")
    store.create()
    store.append({**job_row(job, job_key(job)), **run_job(job), "error": None,
                  "attempts": 1, "seconds": 0.1})
    (row,) = read_rows(store.path)
    (d / "row.json").write_text(json.dumps(row))


def test_every_writer_validates_against_its_schema_file(documents):
    written = {schema_file(name).name for name in documents}
    shipped = {p.name for p in SCHEMA_DIR.glob("*.json")}
    assert written == shipped - NOT_WRITTEN, "a schema file without a writer test, or the reverse"
    for name, path in documents.items():
        body = read_json(path, name)
        assert body["schema"] == name


def test_every_schema_name_in_the_package_has_a_file():
    """Each ``"stlplan.X/N"`` string literal in the package's source names a schema
    file (a new document kind or version comes with its schema)."""
    names = set()
    for src in (REPO / "stlplan").rglob("*.py"):
        names |= set(re.findall(r"""["'](stlplan\.[a-z][a-z.]*/\d+)["']""", src.read_text()))
    assert "stlplan.plan/2" in names and len(names) >= 9, names
    missing = sorted(n for n in names if not schema_file(n).is_file())
    assert not missing, missing


def test_schema_files_are_json_schemas_named_by_their_id():
    for path in SCHEMA_DIR.glob("*.json"):
        body = json.loads(path.read_text())
        Draft202012Validator.check_schema(body)
        assert body["$id"] == "urn:stlplan:" + path.stem, path
        assert body.get("title") and body.get("description"), path


def test_the_report_schema_is_the_solver_report():
    report = load_schema("stlplan.plan/2")["$defs"]["report"]
    fields = dataclasses.fields(SolverReport)
    assert list(report["properties"]) == [f.name for f in fields]
    assert report["required"] == [f.name for f in fields
                                  if f.default is dataclasses.MISSING]


# ------------------------------------------------------- corrupted documents

def _resolve(schema: dict, doc: dict) -> tuple[dict, dict]:
    """Follow ``$ref`` (alone, or beside a description only): (target, its file)."""
    while "$ref" in schema and set(schema) <= {"$ref", "description"}:
        base, _, pointer = schema["$ref"].partition("#")
        doc = _by_id(base) if base else doc
        schema = doc
        for part in filter(None, pointer.split("/")):
            schema = schema[part]
    return schema, doc


def _by_id(urn: str) -> dict:
    """The schema file whose $id is ``urn`` (``urn:stlplan:STEM`` is ``STEM.json``)."""
    return json.loads((SCHEMA_DIR / (urn.removeprefix("urn:stlplan:") + ".json")).read_text())


def typed(schema: dict, path: list, doc: dict) -> str | None:
    """The JSON type the schema (in file ``doc``) demands at ``path``, walking
    properties, additionalProperties, items, allOf and $ref; an anyOf: the union of its
    branches' types; None where it demands nothing."""
    schema, doc = _resolve(schema, doc)
    if "$ref" in schema:                               # a $ref beside other keywords
        rest = {k: v for k, v in schema.items() if k != "$ref"}
        return typed({"allOf": [rest, {"$ref": schema["$ref"]}]}, path, doc)
    for part in schema.get("allOf", ()):
        got = typed(part, path, doc)
        if got:
            return got
    if not path:
        if "anyOf" in schema:
            kinds = [typed(s, [], doc) for s in schema["anyOf"]]
            return None if None in kinds else "|".join(kinds)
        if "enum" in schema or "const" in schema:
            return "enum"
        kind = schema.get("type")
        return "|".join(kind) if isinstance(kind, list) else kind
    head, rest_path = path[0], path[1:]
    if isinstance(head, int):
        return typed(schema["items"], rest_path, doc) if "items" in schema else None
    if head in schema.get("properties", {}):
        return typed(schema["properties"][head], rest_path, doc)
    extra = schema.get("additionalProperties")
    return typed(extra, rest_path, doc) if isinstance(extra, dict) else None


def _leaves(body, path=()):
    if isinstance(body, dict):
        for k, v in body.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(body, list):
        for i, v in enumerate(body[:3]):
            yield from _leaves(v, (*path, i))
    yield list(path)


def _at(body, path):
    for p in path:
        body = body[p]
    return body


def _wrong(kind: str):
    """A value that is not of the JSON ``kind`` (e.g. "number|enum": not a number, not
    one of the allowed strings or null)."""
    return "corrupt" if "object" in kind or "enum" in kind and "string" not in kind \
        else {"corrupt": True}


def _refused(path, name: str, text: str) -> str:
    path.write_text(text)
    with pytest.raises(StlplanError) as info:
        read_json(path, name)
    msg = info.value.message
    assert msg.startswith(f"{path}: "), msg
    return msg


@pytest.mark.parametrize("seed", range(2))
def test_corrupted_documents_are_refused_with_a_located_message(documents, tmp_path, seed):
    rng = random.Random(seed)
    bad = tmp_path / "bad.json"
    for name, src in sorted(documents.items()):
        body = json.loads(src.read_text())
        root = load_schema(name)
        # a required field removed (top level, or of the plan body)
        required = root.get("required") or _resolve(root["allOf"][0], root)[0]["required"]
        field = rng.choice([f for f in required if f != "schema"])
        cut = {k: v for k, v in body.items() if k != field}
        assert f"{field}: missing" in _refused(bad, name, json.dumps(cut))
        # a value of the wrong type somewhere the schema types it
        leaves = [p for p in _leaves(body) if p and p != ["schema"] and typed(root, p, root)]
        for path in rng.sample(leaves, min(5, len(leaves))):
            broken = copy.deepcopy(body)
            kind = typed(root, path, root)
            parent = _at(broken, path[:-1])
            parent[path[-1]] = _wrong(kind)
            msg = _refused(bad, name, json.dumps(broken))
            assert "malformed " in msg and json_path(path) in msg, (name, path, kind, msg)
        # an unknown schema version
        version = dict(body, schema=name.rsplit("/", 1)[0] + f"/{rng.randint(3, 99)}")
        msg = _refused(bad, name, json.dumps(version))
        assert f"schema: expected {name!r}" in msg and version["schema"] in msg


def test_the_cli_refuses_corrupted_inputs_with_exit_2(documents, tmp_path, capsys):
    plan = json.loads(documents["stlplan.plan/2"].read_text())
    plan["agents"]["r"]["inputs"]["ax"][2] = "fast"
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    found = json.loads(documents["stlplan.falsification/1"].read_text())
    found["disturbance"].pop("bound")
    (tmp_path / "found.json").write_text(json.dumps(found))
    (tmp_path / "gain.json").write_text('{"r": [[1, 2], "x"]}')
    good = documents["stlplan.plan/2"]
    for argv, where in (
            (["track", REACH, "--plan", tmp_path / "plan.json"], "agents.r.inputs.ax[2]"),
            (["verify", REACH, "--plan", tmp_path / "plan.json"], "agents.r.inputs.ax[2]"),
            (["track", REACH, "--plan", good, "--disturbance-file", tmp_path / "found.json"],
             "disturbance.bound: missing"),
            (["verify", REACH, "--plan", good, "--gain", tmp_path / "gain.json"], "r[1]")):
        assert main([str(a) for a in argv]) == 2
        err = capsys.readouterr().err
        assert where in err and "Traceback" not in err, (argv, err)


def test_plan_1_files_still_read(documents, tmp_path):
    body = json.loads(documents["stlplan.plan/2"].read_text())
    for key in ("guarantee", "durations", "coefficients", "settings"):
        body.pop(key)
    (tmp_path / "old.json").write_text(json.dumps(dict(body, schema="stlplan.plan/1")))
    from stlplan.results import Plan
    p = Plan.read(str(tmp_path / "old.json"))
    assert p.guarantee == "sampled" and p.robustness == body["robustness"]
