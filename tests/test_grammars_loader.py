"""The LALR tables are cached between processes in the user's own cache folder, and a
cache that does not match the grammar is rebuilt, never trusted."""

from __future__ import annotations

import os
import subprocess
import sys

PARSE = ("from stlplan.grammars_loader import parser; "
         "print(parser('formula', 'formula').parse('F[0, 2] x >= 1').data)")


def _run(cache_home, tmp_path) -> str:
    env = dict(os.environ, XDG_CACHE_HOME=str(cache_home))
    r = subprocess.run([sys.executable, "-c", PARSE], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_cache_is_private_and_a_stale_one_is_rebuilt(tmp_path):
    home = tmp_path / "cache"
    first = _run(home, tmp_path)
    files = list((home / "stlplan").glob("lark-formula-*.cache"))
    assert len(files) == 1
    assert (home / "stlplan").stat().st_mode & 0o077 == 0          # private folder
    files[0].write_bytes(b"0" * 64 + b"\nnot a pickle")              # a stale/foreign file
    assert _run(home, tmp_path) == first                             # rebuilt, same parse
    assert b"not a pickle" not in files[0].read_bytes()


def test_no_cache_when_the_folder_cannot_be_made(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")                  # XDG_CACHE_HOME is a file: no folder in it
    assert _run(blocker, tmp_path)
