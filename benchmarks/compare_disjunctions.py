"""Disjunction encodings compared on the stlpy scenarios (stlplan alone, SCIP, 1 thread):
``binary`` (one binary per disjunct), ``log-obstacles`` and ``log`` (Kurtz and Lin 2022).

Usage: ``python benchmarks/compare_disjunctions.py benchmarks/specs/*.stl``
"""
import sys
from dataclasses import replace
import stlplan
from stlplan.backends import plan
for name in sys.argv[1:]:
    m = stlplan.load_mission(name)
    for mode in ("binary", "log-obstacles", "log"):
        mm = replace(m, options={**m.options, "disjunctions": mode})
        p = plan(mm, margin=0.0, time_limit=120, threads=1)
        r = p.report
        print(f"{name.split('/')[-1]:28} {mode:14} bin {r.binaries:5} rows {r.rows:6} "
              f"{r.solve_seconds:7.2f} s {p.status} obj {r.objective}", flush=True)
