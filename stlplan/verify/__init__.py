"""Reachable sets around plans, collision checks and control-set synthesis.

Modules (each one job):

- ``zonotope``: the set type (linear maps, Minkowski sums, Girard order reduction,
  convex hull, interval hull, support function, planar vertices).
- ``ellipsoid``: ellipsoids and sums of them by support functions; containment.
- ``reach``: closed-loop tubes (recursive and Le Guernic-Girard iterative schemes,
  Girard 2005 continuous-time tubes, the tracking tube of a plan, inter-sample
  enclosures, LQR gains, simulation of disturbed runs).
- ``linearize``: the unicycle linearised along its nominal with the Lagrange remainder
  as disturbance (after Althoff 2008).
- ``hybrid``: hybrid automata with a linear flow per location; tubes along a schedule.
- ``check``: occupancies against obstacles and other agents (clearance per step).
- ``tubes``: a plan's agents' tubes and the safety verdict (``verify_plan``).
- ``synthesis``: ellipsoidal collision-avoidance control sets with cvxpy, and the
  time-varying variant, re-checked by ``check``.
- ``figure``: the tubes drawn; ``command``: ``stlplan verify`` and
  ``stlplan control-sets``.
"""
