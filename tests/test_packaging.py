"""The wheel carries the grammars, so a non-editable install works outside the tree.
(.ci/run goes further: it installs the wheel into a fresh venv and runs `stlplan check`.)"""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_ships_grammars_and_console_script(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "-w", str(tmp_path), str(ROOT)], check=True, timeout=300)
    (wheel,) = tmp_path.glob("stlplan-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "stlplan/grammars/formula.lark" in names
    assert "stlplan/grammars/mission.lark" in names
    assert "stlplan/py.typed" in names
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "stlplan = stlplan.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
    # every package of the source tree ships (stlplan.milp was once left out)
    for init in (ROOT / "stlplan").rglob("__init__.py"):
        assert init.relative_to(ROOT).as_posix() in names
