import fcntl
import os

import pytest
import torch


@pytest.fixture
def float64():
    """Run a test with float64 as the default dtype, so that oracle comparisons can be tight."""
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


@pytest.fixture
def torchrun_lock(tmp_path_factory):
    """One torchrun launch at a time across pytest-xdist workers: ``--standalone`` finds its ports by binding and
    releasing them, so two launched at once can be handed the same one."""
    with open(tmp_path_factory.getbasetemp().parent / "torchrun.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


# two pytest-xdist workers on two cores: one torch thread each, not two fighting over a core; the same for the
# processes the tests start (CLI runs, benchmarks, torchrun), whose idle OpenMP threads would spin on the other core
torch.set_num_threads(1)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
