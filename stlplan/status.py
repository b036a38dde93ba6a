"""One status vocabulary for every plan and report, and one table to exit codes.

The table maps verdicts to exit codes (docs/design.md, "Status"; issue 13).

``Status`` is a ``str`` enum, so ``plan.status == "optimal"`` and JSON output keep
working; ``Status.of`` also reads the names that older plan files used.

>>> Status.of("feasible-at-time-limit") is Status.FEASIBLE
True
>>> exit_code(Status.FEASIBLE, satisfied=True)
3
>>> exit_code(Status.OPTIMAL, satisfied=True)
0
"""

from __future__ import annotations

import enum


class Status(str, enum.Enum):
    """How a planner (or any long computation) ended.

    A ``str`` enum: a member equals its value (``Status.OPTIMAL == "optimal"``), which
    is also what plan files and JSON reports hold. ``exit_code`` maps it to the
    command's exit code.
    """

    OPTIMAL = "optimal"             #: a plan, optimality proved (or a feasibility problem solved)
    FEASIBLE = "feasible"           #: a plan, optimality NOT proved (gap or time limit); see gap
    INFEASIBLE = "infeasible"       #: proved: no plan exists within the horizon
    INTERRUPTED = "interrupted"     #: the user stopped it (Ctrl-C); the best plan, if any, kept
    TIME_LIMIT = "time-limit"       #: the time limit came before any plan
    ERROR = "error"                 #: the solver failed (numerical trouble, fractional binaries)

    def __str__(self) -> str:
        return self.value

    @classmethod
    def of(cls, text: str | Status) -> Status:
        """Return the status named ``text``, also under the older names in plan files.

        Parameters
        ----------
        text : str or Status
            A status value (``"optimal"``, ``"time-limit"``, ...), an older name
            (``"feasible-at-time-limit"``), or a status.

        Returns
        -------
        Status
            The status.

        Raises
        ------
        StlplanError
            If ``text`` names no status.
        """
        if isinstance(text, Status):
            return text
        try:
            return cls(_OLD_NAMES.get(text, text))
        except ValueError:
            from stlplan.errors import StlplanError
            raise StlplanError(f"unknown status {text!r}; expected one of "
                               + ", ".join(s.value for s in cls)) from None


_OLD_NAMES = {"feasible-at-time-limit": "feasible", "time-limit-without-solution": "time-limit"}

#: exit codes (docs/design.md, "Errors"; README, "Exit codes")
EXIT_OK, EXIT_NO, EXIT_USAGE, EXIT_UNKNOWN, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 70, 130


def exit_code(status: Status, satisfied: bool | None = None) -> int:
    """Map how a command's plan ended, and the monitor's judgement, to its exit code.

    Parameters
    ----------
    status : Status
        How the plan (or computation) ended.
    satisfied : bool, optional
        Whether the monitor judged the result satisfied (None: no result to judge).

    Returns
    -------
    int
        0 optimal and satisfied; 1 proved infeasible, or a result the monitor rejects;
        3 gave up with the best result kept (gap or time limit, solver error);
        130 interrupted (docs/design.md, "Status").
    """
    if status is Status.INTERRUPTED:
        return EXIT_INTERRUPTED
    if status is Status.INFEASIBLE:
        return EXIT_NO
    if status in (Status.TIME_LIMIT, Status.ERROR, Status.FEASIBLE):
        return EXIT_UNKNOWN
    return EXIT_OK if satisfied else EXIT_NO
