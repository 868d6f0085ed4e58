import pytest
import torch

# The tests' tensors are small: one intra-op thread is faster for them, and it keeps the
# suite from stalling when other processes hold the machine's cores.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def denormals_kept():
    """The tasks flush denormal floats for the whole process (tasks.settings.flush_denormals);
    each test starts from the default again, so no test depends on another's order."""
    yield
    torch.set_flush_denormal(False)
