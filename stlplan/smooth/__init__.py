"""Smooth plans (issue 16): Bezier curves, certified distances, MILP encoding, NLP.

The Bernstein/Bezier toolkit (``bernstein``), certified distances (``distance``), the
continuous-time MILP encoding (``encode``) and its planner
(``planner.plan_bernstein``); the NLP refinement lives in ``nlp``, teams in ``teams``.
"""
