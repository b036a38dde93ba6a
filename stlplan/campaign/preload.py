"""What a campaign worker loads before its first job, so that it costs what the others do.

Issue 19, "Engine". Importing this module imports the job function's modules
(planners and solvers, simulation, verification, the monitor) and builds the mission
and formula parsers; that is about 1-5 s per process on the shared development
machine (benchmarks/README.md, "Campaign engine").

It is the engine's ``preload`` for campaigns (``run_campaign``): the local cluster's
fork server imports it once and every worker is forked with it loaded; on other
clusters a worker plugin imports it as each worker starts. A user's own Dask workers
can load it too: ``dask worker --preload stlplan.campaign.preload``.
"""

from __future__ import annotations

import stlplan.backends  # noqa: F401
import stlplan.campaign.sweep  # noqa: F401
import stlplan.control.command  # noqa: F401
import stlplan.control.coordination  # noqa: F401
import stlplan.logic.robustness  # noqa: F401
import stlplan.milp.planner  # noqa: F401
import stlplan.verify.tubes  # noqa: F401
from stlplan.grammars_loader import parser

for _grammar, _start in (("mission", "start"), ("formula", "formula")):
    parser(_grammar, _start)
