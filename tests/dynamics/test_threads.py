"""neurofuzzy.utils.threads: who decides the intra-op thread count, and that the caller's setting comes back."""

import pytest
import torch

from neurofuzzy.utils import threads as th


@pytest.fixture(autouse=True)
def _clean(monkeypatch):
    for var in (th.THREADS_ENV, "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(var, raising=False)
    before = torch.get_num_threads()
    torch.set_num_threads(th._TORCH_DEFAULT)
    yield
    th.set_threads(None)
    torch.set_num_threads(before)


def test_by_the_work():
    assert th.threads_for(10, crossover=100) == 1
    assert th.threads_for(100, crossover=100) == th._TORCH_DEFAULT


def test_order_explicit_override_env_user(monkeypatch):
    monkeypatch.setenv(th.THREADS_ENV, "3")
    assert th.threads_for(10) == 3
    th.set_threads(2)
    assert th.threads_for(10) == 2
    assert th.threads_for(10, threads=5) == 5
    th.set_threads(None)
    monkeypatch.delenv(th.THREADS_ENV)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert th.threads_for(10**9) == torch.get_num_threads()  # the user's environment is honoured


def test_a_user_set_num_threads_wins():
    torch.set_num_threads(th._TORCH_DEFAULT + 1)
    assert th.threads_for(1) == th._TORCH_DEFAULT + 1


def test_context_restores_the_callers_setting():
    before = torch.get_num_threads()
    with th.intra_op_threads(1, crossover=10) as n:
        assert n == 1 and torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError):
        with th.intra_op_threads(1, threads=2):
            assert torch.get_num_threads() == 2
            raise RuntimeError("inside")
    assert torch.get_num_threads() == before


def test_a_count_set_by_an_enclosing_call_is_not_a_users_setting():
    """A call nested in another's block chooses by its own work; a user's count set inside the block still wins."""
    with th.intra_op_threads(1, crossover=10):  # the outer call's small work: one thread
        assert torch.get_num_threads() == 1
        assert th.threads_for(100, crossover=10) == th._TORCH_DEFAULT  # not the outer call's 1
        with th.intra_op_threads(100, crossover=10) as n:
            assert n == th._TORCH_DEFAULT
        torch.set_num_threads(th._TORCH_DEFAULT + 1)  # the user's own call, inside the block
        assert th.threads_for(1, crossover=10) == th._TORCH_DEFAULT + 1
    torch.set_num_threads(th._TORCH_DEFAULT + 1)
    with th.intra_op_threads(1, crossover=10) as n:  # a user's count outside any block is still the user's
        assert n == th._TORCH_DEFAULT + 1 and th.threads_for(100, crossover=10) == th._TORCH_DEFAULT + 1


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_counts_are_refused(bad, monkeypatch):
    with pytest.raises(ValueError, match=r"must be a positive integer number of threads"):
        th.threads_for(1, threads=bad)
    if str(bad) != "2":  # "2" in the environment is a valid count
        monkeypatch.setenv(th.THREADS_ENV, str(bad))
        with pytest.raises(ValueError, match=r"\$NEUROFUZZY_THREADS must be a positive integer"):
            th.threads_for(1)


def test_scoped_threads_restores_the_override():
    th.set_threads(3)
    with th.scoped_threads(1):
        assert th.threads_for(10**9) == 1
    assert th.threads_for(1) == 3
    with th.scoped_threads(None):
        assert th.threads_for(1) == 3


def test_simulate_picks_kernel_threads_by_q(monkeypatch):
    """The kernel's thread count is chosen from Q before the tensor-path setting changes torch's count."""
    import importlib

    from neurofuzzy.dynamics import remus100, simulate

    kernel = importlib.import_module("neurofuzzy.dynamics.kernel")
    sim = importlib.import_module("neurofuzzy.dynamics.simulate")  # the module (the package exports the function)

    if kernel.load_kernel() is None:
        pytest.skip("no C compiler")
    seen = []
    real = sim._Run.integrate_kernel

    def spy(self, fn, terms, law, cmd_sched, bar, strict, n_threads):
        seen.append(n_threads)
        return real(self, fn, terms, law, cmd_sched, bar, strict, n_threads)

    monkeypatch.setattr(sim._Run, "integrate_kernel", spy)
    t = torch.arange(3, dtype=torch.float64) * 0.1
    x0 = torch.zeros(12, dtype=torch.float64)
    x0[6] = 1.0
    cmd = torch.tensor([0.0, 0.0, 1000.0], dtype=torch.float64).expand(3, 3)
    for Q in (8, sim.KERNEL_THREAD_CROSSOVER):
        simulate(remus100(z_g=torch.full((Q,), 0.02)), x0, cmd, t)
    assert seen == [1, th._TORCH_DEFAULT]
