"""Validated argparse types: one per kind of number or path, used by every command, so a
bad option is refused by argparse (exit 2, a message naming the option and what was
expected) before any file is read, any solve or any simulation starts (issue 14).

>>> SECONDS("2.5")
2.5
>>> SECONDS("nan")
Traceback (most recent call last):
argparse.ArgumentTypeError: expected a positive number of seconds (at most 1e20), got 'nan'
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

#: the largest value a C ``int`` option of the solvers takes (seeds, counts)
INT_MAX = 2**31 - 1


def real(expected: str, lo: float | None = None, strict: bool = False,
         hi: float = math.inf) -> Callable[[str], float]:
    """A type accepting finite numbers in [lo, hi] (``strict``: lo excluded; lo None:
    no lower bound); ``expected`` says what is wanted, e.g. "a positive number of
    seconds"."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        ok = (math.isfinite(v) and v <= hi
              and (lo is None or (v > lo if strict else v >= lo)))
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    parse.__name__ = expected
    return parse


def integer(expected: str, lo: int = 0, hi: int = INT_MAX) -> Callable[[str], int]:
    """A type accepting whole numbers in [lo, hi] written as integers ("3", not "3.0")."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    parse.__name__ = expected
    return parse


# Numbers, by kind. Units: time units / seconds, metres, Hz, radians.
#: SCIP takes time limits up to 1e20 s
SECONDS = real("a positive number of seconds (at most 1e20)", 0, strict=True, hi=1e20)
TIME_STEP = real("a positive time step (time units)", 0, strict=True)
RATE = real("a positive rate in Hz", 0, strict=True)
LENGTH = real("a length >= 0 in metres", 0)
POSITIVE_LENGTH = real("a positive length in metres", 0, strict=True)
BOUND = real("a bound >= 0", 0)
MARGIN = real("a positive robustness margin", 0, strict=True)
TOLERANCE = real("a tolerance >= 0", 0)
GAP = real("a relative gap >= 0", 0)
THRESHOLD = real("a finite number")
POSITIVE = real("a positive number", 0, strict=True)
ANGLE = real("a finite angle in radians")
ORDER = real("a number >= 1 (generators per state dimension)", 1)
COUNT = integer("a whole number >= 1", 1)
STEPS = integer("a whole number of steps >= 0", 0)
SAMPLES = integer("a whole number of samples >= 0", 0)
THREADS = integer("a whole number of threads in 1..64", 1, 64)
SEED = integer(f"a seed: a whole number in 0..{INT_MAX}", 0)


class InputPath(str):
    """A file path the command reads (``input_path``): the outputs may not be one."""


class OutputPath(str):
    """A file path the command writes (``output_path``); ``stlplan.cli.main`` checks,
    before any work, that it differs from every input and every other output."""


def input_path(text: str) -> InputPath:
    """An input file's path (read by the command's own loader, which names it when it
    is missing)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file name, got ''")
    return InputPath(text)


def output_path(text: str) -> OutputPath:
    """An output file's path, checked now: its folder exists and is writable, it is not
    a directory or a read-only file (``stlplan.io.check_writable``)."""
    from stlplan.errors import StlplanError
    from stlplan.io import check_writable
    if not text:
        raise argparse.ArgumentTypeError("expected a file name, got ''")
    try:
        check_writable(text)
    except StlplanError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None
    return OutputPath(text)


def model_path(text: str) -> OutputPath:
    """``--write-model``: an output path (``output_path``) ending in .mps or .lp, checked
    before the model is built."""
    path = output_path(text)
    if not path.endswith((".mps", ".lp")):
        raise argparse.ArgumentTypeError(f"expected a .mps or .lp file, got {text!r}")
    return path


def trigger(text: str) -> str:
    """A ``--trigger`` of ``track``/``run``: ``periodic:T``, ``state:DELTA``, ``tube:EPS``
    or ``continuous``, checked by the trigger parser itself."""
    from stlplan.control.triggers import parse_trigger
    from stlplan.errors import StlplanError
    try:
        parse_trigger(text, 1.0)
    except StlplanError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None
    return text
