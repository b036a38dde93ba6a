"""The MILP backend: formula and dynamics as mixed-integer linear rows, solved by
SCIP (default) or HiGHS through one sparse model."""
