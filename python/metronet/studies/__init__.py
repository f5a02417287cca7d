"""Studies beyond one adjustment, serially in this process or on
dask.distributed (`pip install metronet[distributed]`: a LocalCluster on
this machine, or any scheduler's address), bit for bit the same results
whatever the number of workers (docs/scale-out.md).

    from metronet import load_network, studies
    net = load_network("sled.json")
    mc = studies.monte_carlo(net, 1000, seed=1, scheduler="local:2")
    result = net.adjust().with_monte_carlo(mc)   # points gain mc_sx_mm ...
"""

from .runner import check_scheduler
from .sampling import MonteCarloResult, monte_carlo

__all__ = ["MonteCarloResult", "check_scheduler", "monte_carlo"]
