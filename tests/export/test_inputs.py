"""The predictor's inputs tried as a user would: NaN or inf in x0, x, u or p, a batch of 0, a time length of 0 and an
empty ``alphas`` each give one line naming the argument, on the eager predictor, the loaded ``predictor.ts`` and
the loaded ``predictor.pt2`` (one model step: the checks it keeps, as graph operations, are dtype, NaN/inf and
the batch of 0; torch's own guards check its sizes). Before, NaN ran through to NaN states, NaN in p failed with
``index -9223372036854775808 is out of bounds`` and a batch of 0 or an empty ``alphas`` inside a reshape."""

import pytest
import torch

from tests.export.conftest import cruise

F64 = torch.float64
FINITE = "; the predictor needs finite values (a NaN would run through the model into NaN states)"


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _with(t, index, value):
    t = t.clone()
    t[index] = value
    return t


def _cases():
    """(name, call(module, x0, x, u, p) for rollout-like modules, expected line)."""
    nan, inf = float("nan"), float("inf")
    return [
        ("nan_x0", lambda m, x0, x, u, p: m.rollout(_with(x0, (1, 6), nan), u, p),
         "x0[1, 6] (state u) is nan" + FINITE),
        ("inf_x0_tube", lambda m, x0, x, u, p: m.alpha_tube(_with(x0, (0, 2), -inf), u, torch.ones(1, dtype=F64)),
         "x0[0, 2] (state z) is -inf" + FINITE),
        ("nan_x_step", lambda m, x0, x, u, p: m.step(_with(x, (0, 14), nan), u[:, 0], p),
         "x[0, 14] (state actual_n) is nan" + FINITE),
        ("inf_u", lambda m, x0, x, u, p: m.rollout(x0, _with(u, (1, 3, 2), inf), p),
         "u[1, 3, 2] (control n) is inf" + FINITE),
        ("nan_u_step", lambda m, x0, x, u, p: m.step(x, _with(u[:, 0], (0, 0), nan), p),
         "u[0, 0] (control delta_r) is nan" + FINITE),
        ("nan_p", lambda m, x0, x, u, p: m.rollout(x0, u, _with(p, (0, 1), nan)),
         "p[0, 1] (parameter C_d) is nan" + FINITE),
        ("nan_p_step", lambda m, x0, x, u, p: m.step(x, u[:, 0], _with(p, (1, 4), nan)),
         "p[1, 4] (parameter delta_max) is nan" + FINITE),
        ("batch_0", lambda m, x0, x, u, p: m.rollout(x0[:0], u[:0], p[:0]),
         "x0 has a batch of 0 vehicles; give at least one row"),
        ("batch_0_step", lambda m, x0, x, u, p: m.step(x[:0], u[:0, 0], p[:0]),
         "x has a batch of 0 vehicles; give at least one row"),
        ("time_0", lambda m, x0, x, u, p: m.rollout(x0, u[:, :0], p),
         "u has a time length of 0 steps; give at least one control per vehicle, u (batch, time >= 1, 3)"),
        ("time_0_tube", lambda m, x0, x, u, p: m.alpha_tube(x0, u[:, :0], torch.ones(1, dtype=F64)),
         "u has a time length of 0 steps; give at least one control per vehicle, u (batch, time >= 1, 3)"),
        ("no_alphas", lambda m, x0, x, u, p: m.alpha_tube(x0, u, torch.zeros(0, dtype=F64)),
         "alphas is empty; give at least one level in [0, 1], e.g. torch.tensor([0.0, 0.5, 1.0])"),
    ]


CASES = _cases()


def _inputs(command_files):
    x0, u, p = cruise(batch=2, steps=4)
    with torch.no_grad():
        x = command_files.pred.initial_state(x0, u[:, 0], p)
    return x0, x, u, p


@pytest.mark.parametrize("name,call,line", CASES, ids=[c[0] for c in CASES])
def test_eager_and_loaded_ts_give_one_line_naming_the_argument(command_files, name, call, line):
    args = _inputs(command_files)
    with pytest.raises(ValueError) as eager:
        call(command_files.pred, *args)
    assert str(eager.value) == line
    with pytest.raises(torch.jit.Error) as scripted:  # TorchScript's traceback, then the line
        call(command_files.scripted, *args)
    assert str(scripted.value).strip().splitlines()[-1] == "builtins.ValueError: " + line


STEP_CASES = [
    ("nan_x", lambda x, u, p: (_with(x, (0, 14), float("nan")), u, p), "x holds NaN or inf" + FINITE),
    ("inf_u", lambda x, u, p: (x, _with(u, (1, 2), float("inf")), p), "u holds NaN or inf" + FINITE),
    ("nan_p", lambda x, u, p: (x, u, _with(p, (0, 0), float("nan"))), "p holds NaN or inf" + FINITE),
    ("batch_0", lambda x, u, p: (x[:0], u[:0], p[:0]), "x has a batch of 0 vehicles; give at least one row"),
]


@pytest.mark.parametrize("name,change,line", STEP_CASES, ids=[c[0] for c in STEP_CASES])
def test_the_loaded_pt2_step_gives_one_line_naming_the_argument(command_files, name, change, line):
    _, x, u, p = _inputs(command_files)
    with pytest.raises(RuntimeError) as info:
        command_files.step(*change(x, u[:, 0], p))
    assert str(info.value) == line
    with torch.no_grad():  # and good inputs still step
        assert bool(torch.isfinite(command_files.step(x, u[:, 0], p)).all())


def test_p_far_outside_the_support_is_flagged_not_refused(command_files):
    """A user may probe outside the support: p at 100x computes, and outside_support says so."""
    x0, x, u, p = _inputs(command_files)
    far = 100.0 * command_files.pred.fuzzy_upper.expand(2, 5)
    for m in (command_files.pred, command_files.scripted):
        assert m.outside_support(far).tolist() == [True, True] and m.outside_support(p).tolist() == [False, False]
        with torch.no_grad():
            m.rollout(x0, u, far)
    with torch.no_grad():
        command_files.step(x, u[:, 0], far)
