"""How the multi-process tests start their ranks."""

from typing import Any

import torch.multiprocessing as mp

# forked from a server that has imported these once; spawned, every rank of every test would import them anew (seconds)
PRELOAD = ["torch", "gymnasium", "stable_baselines3", "sb3_kfac"]


def rank_context() -> Any:
    """A multiprocessing context for a test's ranks: a preloaded forkserver where the platform has one, else spawn."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    context = mp.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)
    return context
