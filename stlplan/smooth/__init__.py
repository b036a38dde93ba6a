"""Smooth plans: Bernstein/Bezier toolkit (``bernstein``), certified distances
(``distance``), the continuous-time MILP encoding (``encode``) and its planner
(``planner.plan_bernstein``); the NLP refinement lives in ``nlp`` (issue 16)."""
