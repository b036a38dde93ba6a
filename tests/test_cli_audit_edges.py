"""CLI edge cases found by the audits (the parts in stlplan/cli.py and the milp package)."""

from stlplan.cli import main
from tests.conftest import REPO


def test_online_on_a_directory_is_bad_input(tmp_path, capsys):
    assert main(["monitor", "--online", "--formula", "x >= 0", str(tmp_path)]) == 2
    assert "cannot read trace" in capsys.readouterr().err


def test_online_names_the_first_sample_time(tmp_path, capsys):
    csv = tmp_path / "late.csv"
    csv.write_text("time,x\n5,1\n6,2\n7,3\n")
    assert main(["monitor", "--online", "--formula", "x >= 0", str(csv)]) == 0
    out = capsys.readouterr().out
    assert "(at t = 5;" in out and "at t = 0" not in out


def test_explain_under_a_weak_policy_on_a_short_trace_says_why_not(tmp_path, capsys):
    csv = tmp_path / "short.csv"
    csv.write_text("time,x\n0,1\n1,2\n")
    code = main(["monitor", "--formula", "G[0,5] x >= 0", str(csv), "--policy", "weak",
                 "--explain"])
    out = capsys.readouterr().out
    assert code in (0, 3) and "explain    not available" in out


def test_fmt_refuses_options_it_would_ignore(capsys):
    assert main(["fmt", "--dialect", "MITL", str(REPO / "specs" / "task1.stl")]) == 2
    assert main(["fmt", "--formula", "F x >= 1", "--set", "a=1"]) == 2
    err = capsys.readouterr().err
    assert "--dialect applies to --formula" in err and "a --formula has none" in err


def test_a_non_convex_region_is_named_where_declared(tmp_path, capsys):
    spec = tmp_path / "nc.stl"
    spec.write_text("mission nc\ntime step 1 horizon 5\nworkspace box(0, 10, 0, 10)\n"
                    "region L = polygon((1, 1), (5, 1), (5, 5), (3, 2), (1, 5))\n"
                    "agent r : single_integrator { start (0.5, 0.5)  input |vx| <= 1, "
                    "|vy| <= 1 }\nrequire F in(L)\n")
    assert main(["plan", str(spec)]) == 2
    assert "nc.stl:4:8: error: region L: the milp backend needs convex regions" in \
        capsys.readouterr().err


def test_a_predicate_below_the_solvers_tolerance_is_refused_not_called_infeasible(tmp_path,
                                                                                   capsys):
    # 1e-9 * x >= 1e-9 holds with robustness up to 7.5e-9; SCIP dropped the coefficient
    # and `plan` said "no trajectory ... satisfies the formula"
    spec = tmp_path / "tiny.stl"
    spec.write_text("mission tiny\ntime step 1 horizon 8\nworkspace box(0, 10, 0, 10)\n"
                    "agent r : single_integrator { start (0.5, 0.5)  input |vx| <= 1, "
                    "|vy| <= 1 }\nrequire F[0,8] (1e-9*r.x >= 1e-9)\n")
    assert main(["plan", str(spec)]) == 2
    assert "tiny.stl:5:17: error: the milp backend cannot weigh a predicate" in \
        capsys.readouterr().err


def test_track_refuses_a_plan_that_does_not_start_at_the_start(tmp_path, capsys):
    import json

    from stlplan.backends import plan
    from stlplan.mission.loader import load_mission
    spec = REPO / "specs" / "reach_avoid.stl"
    body = json.loads(plan(load_mission(spec)).to_json())
    path = tmp_path / "p.json"
    path.write_text(json.dumps(body))
    assert main(["track", str(spec), "--plan", str(path)]) in (0, 1)
    for agent in body["agents"].values():
        agent["states"]["x"][0] += 3.0                  # judged from elsewhere before
    path.write_text(json.dumps(body))
    capsys.readouterr()
    assert main(["track", str(spec), "--plan", str(path)]) == 2
    assert "starts at x = " in capsys.readouterr().err


def test_no_epsilon_robust_plan_is_not_called_no_plan(capsys):
    # reach_avoid is satisfiable; its 3-robust formula is not (the goal shrinks to nothing)
    assert main(["plan", str(REPO / "specs" / "reach_avoid.stl"), "--epsilon", "3"]) == 1
    err = capsys.readouterr().err
    assert "satisfies the formula 3-robustly" in err and "may be satisfiable" in err


def test_monitor_reads_x_as_one_mission_step_on_a_dense_plan(tmp_path, capsys):
    # the automata plan has 4 samples per step: `monitor SPEC PLAN` read X as the next
    # sample and called the plan `plan` had judged satisfied violated
    spec = tmp_path / "x.stl"
    spec.write_text("mission x\ndialect MITL\ntime step 1 horizon 3\nworkspace box(0, 3, 0, 3)\n"
                    "region A = box(1, 2, 0, 1)\nagent robot : unicycle { start (0.5, 0.5) }\n"
                    "require X (X (A))\noption backend = automata\n")
    out = tmp_path / "x.json"
    assert main(["plan", str(spec), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["monitor", str(spec), str(out)]) == 0
    assert "verdict    satisfied" in capsys.readouterr().out
