"""Start or join Ray the same way for every script: a loopback-only local instance, or a cluster.

Ray decides its node address when ``ray`` is first imported, so ``init`` sets the environment
before importing it. A local instance (``address=None``) binds to 127.0.0.1 only
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` is Ray's switch that makes a node use the loopback
address, whatever the platform) and sends no usage statistics; it cannot take other nodes, which
is what a laptop or CI wants. With an address (``"auto"``, ``"HOST:6379"``), Ray joins that
cluster and the node's own address is used.

Code that Ray ships to other processes (env creators, Tune trainables) lives in ``integrations``,
which is not installed as a package: ``ship_by_value`` makes Ray pickle such a module's functions
by value, so a cluster's nodes need only ``tow_env`` itself installed (``pip install
"tow_env[ray]"``), not this checkout.
"""

from __future__ import annotations

import os
import sys
from types import ModuleType
from typing import Any

LOCAL_ENV = {
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",  # a local node on 127.0.0.1, not the machine's address
    "RAY_USAGE_STATS_ENABLED": "0",  # no usage report to the outside
}


def init(address: str | None = None, num_cpus: int | None = None, **kwargs: Any) -> Any:
    """``ray.init`` on a loopback-only local instance (``address=None``) or on cluster ``address``.

    :param address: Ray cluster address (``"auto"``, ``"HOST:6379"``); None starts a local instance.
    :param num_cpus: CPUs of a local instance (None: all); ignored when joining a cluster.
    :param kwargs: more ``ray.init`` arguments (``include_dashboard`` defaults to False).
    :return: ``ray.init``'s context.
    """
    if address is None:
        if "ray" in sys.modules and os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") != "0":
            raise RuntimeError(
                "ray was imported before integrations.ray_setup.init: its local node would not be loopback-only"
            )
        for key, value in LOCAL_ENV.items():
            os.environ.setdefault(key, value)
    import ray

    kwargs.setdefault("include_dashboard", False)
    if address is None:
        return ray.init(num_cpus=num_cpus, **kwargs)
    return ray.init(address=address, **kwargs)


def ship_by_value(module: ModuleType) -> None:
    """Have Ray pickle ``module``'s functions and classes by value (no import on the workers)."""
    if module.__name__ == "__main__":
        return  # cloudpickle already ships __main__ by value
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(module)
