"""``stlplan monitor`` edge cases found by the monitor audit (lead's part, stlplan/cli.py)."""

from stlplan.cli import main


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
