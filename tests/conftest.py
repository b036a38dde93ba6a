"""Shared fixtures: the repository root and a runner for the real ``stlplan`` command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run_stlplan(*args, cwd: Path | str = REPO, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m stlplan ARGS`` in a subprocess (text mode, output captured)."""
    return subprocess.run([sys.executable, "-m", "stlplan", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def stlplan_cli():
    """The ``run_stlplan`` function, as a fixture."""
    return run_stlplan


def planned(spec: Path | str, tmp_path_factory, backend: str | None = None):
    """(mission, plan, plan file) of ``spec``, planned in this process (the default
    backend and solver unless ``backend``), the plan written as JSON to a fresh folder."""
    from stlplan.backends import plan
    from stlplan.mission.loader import load_mission
    mission = load_mission(spec)
    p = plan(mission) if backend is None else plan(mission, backend)
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    path.write_text(p.to_json())
    return mission, p, path
