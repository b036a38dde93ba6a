"""Re-draw the README's gallery: every figure a command makes, from the shipped specs,
shrunk to docs/gallery/*.png (640 px wide). Run from the repository root:

    python docs/gallery.py            # about two minutes on a quiet 2-core machine

Each figure is made by the command printed beside it, exactly as a user would run it.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "gallery"


def _commands(tmp: Path) -> list[tuple[str, list[str]]]:
    s = ROOT / "specs"
    plan, coop = tmp / "plan.json", tmp / "unicycle.json"
    return [
        ("plan", ["plan", s / "task1.stl", "--quiet", "--time-limit", "120",
                  "--plot", OUT / "plan.png", "--plot-time", OUT / "plan_time.png"]),
        ("rooms", ["plan", s / "rooms.stl", "--quiet", "--plot", OUT / "rooms.png"]),
        ("bernstein", ["plan", s / "smooth_reach_avoid.stl", "--backend", "bernstein",
                       "--quiet", "--plot-control-points", OUT / "bernstein.png"]),
        ("reach", ["plan", s / "verify" / "disturbed_reach.stl", "--quiet", "-o", plan]),
        ("track", ["track", plan, "--spec", s / "verify" / "disturbed_reach.stl",
                   "--plant", "double_integrator", "--disturbance", "0.05",
                   "--plot", OUT / "track.png"]),
        ("verify", ["verify", plan, "--spec", s / "verify" / "disturbed_reach.stl",
                    "--disturbance", "0.02", "--plot", OUT / "verify.png"]),
        ("coordinate", ["coordinate", s / "coop_switching.stl", "--plot",
                        OUT / "coordinate.png"]),
        ("formation", ["formation", s / "formation_square.stl", "--plot",
                       OUT / "formation.png"]),
        ("follow", ["follow", s / "follow_shrunk_circle.stl", "--plot", OUT / "follow.png"]),
        ("unicycle", ["plan", s / "unicycle_seed.stl", "--quiet", "-o", coop]),
        ("falsify", ["falsify", s / "unicycle_seed.stl", "--plan", coop, "--budget", "60",
                     "--disturbance", "0.05",
                     "--plot", OUT / "falsify.png"]),
    ]


def main() -> int:
    from PIL import Image
    OUT.mkdir(parents=True, exist_ok=True)
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in _commands(Path(tmp)):
            cmd = [sys.executable, "-m", "stlplan", *map(str, argv)]
            print("$ stlplan", " ".join(str(a).replace(str(ROOT) + "/", "").replace(tmp, "TMP")
                                        for a in argv),
                  flush=True)
            r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            if r.returncode not in (0, 1):       # 1: a violated verdict still draws
                failed.append(name)
                print(r.stderr.strip()[-400:], file=sys.stderr)
    for png in OUT.glob("*.png"):
        with Image.open(png) as im:
            if im.width > 640:
                im.thumbnail((640, 640 * im.height // im.width))
                im.save(png, optimize=True)
    print(f"gallery: {len(list(OUT.glob('*.png')))} figures in {OUT.relative_to(ROOT)}"
          + (f"; FAILED: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
