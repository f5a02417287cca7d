"""Studies beyond one adjustment, serially in this process or on
dask.distributed (`pip install metronet[distributed]`: a LocalCluster on
this machine, or any scheduler's address), bit for bit the same results
whatever the number of workers (docs/scale-out.md).

    from metronet import load_network, studies
    net = load_network("sled.json")
    mc = studies.monte_carlo(net, 1000, seed=1, scheduler="local:2")
    result = net.adjust().with_monte_carlo(mc)   # points gain mc_sx_mm ...
    outcomes = studies.batch(["a.xlsx", "b.json"], "results/", scheduler="local")
    rows = studies.plan_variants(load_network("plan.xlsx", planned=True), layouts)
"""

from .batch import Outcome, batch
from .runner import check_scheduler
from .sampling import MonteCarloResult, monte_carlo
from .variants import plan_variants

__all__ = ["MonteCarloResult", "Outcome", "batch", "check_scheduler", "monte_carlo", "plan_variants"]
