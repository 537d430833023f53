import pytest
import torch


@pytest.fixture
def float64():
    """Run a test with float64 as the default dtype, so that oracle comparisons can be tight."""
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


# two pytest-xdist workers on two cores: one torch thread each, not two fighting over a core
torch.set_num_threads(1)
