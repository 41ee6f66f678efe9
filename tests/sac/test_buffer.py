import numpy as np
import torch

from qarl_bench.sac.buffer import ReplayBuffer, make_rows
from qarl_bench.sac.seeding import torch_streams


def _rows(k, step):
    obs = np.full((k, 2), step, dtype=np.float32) + np.arange(k)[:, None] * 100
    return torch.from_numpy(make_rows(obs, obs[:, :1] * 0 + 0.5, np.full(k, step * 1.0),
                                      obs + 1, np.zeros(k), np.full(k, 0.01)))


def test_insert_is_per_seed_and_fields_come_back():
    buf = ReplayBuffer(2, 10, 2, 1, "cpu")
    for step in range(4):
        buf.add(_rows(2, step))
    assert buf.size == 4 and buf.pos == 4
    batch = buf.sample(50, torch_streams([0, 1], "update"))
    assert batch.obs.shape == (2, 50, 2) and batch.action.shape == (2, 50, 1)
    # seed 1's rows carry its own offset; nothing of seed 0 leaks into it
    assert torch.all(batch.obs[1, :, 0] >= 100) and torch.all(batch.obs[0, :, 0] < 100)
    assert torch.equal(batch.next_obs, batch.obs + 1)
    assert torch.equal(batch.reward, batch.obs[:, :, 0] - torch.tensor([[0.0], [100.0]]))
    assert torch.all(batch.temperature == torch.tensor(0.01))
    assert batch.reward.max() <= 3


def test_wraps_around_at_capacity():
    buf = ReplayBuffer(1, 3, 2, 1, "cpu")
    for step in range(5):
        buf.add(_rows(1, step))
    assert buf.size == 3 and buf.pos == 2
    assert sorted(buf.data[0, :, 0].tolist()) == [2.0, 3.0, 4.0]


def test_sampling_of_a_seed_ignores_its_neighbours():
    a = ReplayBuffer(1, 10, 2, 1, "cpu")
    b = ReplayBuffer(3, 10, 2, 1, "cpu")
    for step in range(6):
        a.add(_rows(3, step)[1:2] - torch.tensor([100.0, 100.0, 0, 0, 100.0, 100.0, 0, 0]))
        b.add(_rows(3, step))
    ia = a.sample(20, torch_streams([7], "update"))
    ib = b.sample(20, torch_streams([3, 7, 9], "update"))
    assert torch.equal(ia.reward[0], ib.reward[1])


def test_state_round_trip():
    buf = ReplayBuffer(2, 10, 2, 1, "cpu")
    for step in range(3):
        buf.add(_rows(2, step))
    other = ReplayBuffer(2, 10, 2, 1, "cpu")
    other.load_state_dict(buf.state_dict())
    assert torch.equal(other.data, buf.data) and other.size == 3 and other.pos == 3


def test_make_rows_lays_every_field_where_the_row_layout_says():
    from qarl_bench.sac.layout import RowLayout

    layout = RowLayout(obs=3, act=2)
    obs, action, next_obs = np.array([[1.0, 2, 3]]), np.array([[4.0, 5]]), np.array([[6.0, 7, 8]])
    row = make_rows(obs, action, np.array([9.0]), next_obs, np.array([1.0]), np.array([0.5]))[0]
    assert row.shape == (layout.width,) == (11,)
    assert row[:3].tolist() == [1, 2, 3] and row[layout.action].tolist() == [4, 5]
    assert row[layout.reward] == 9 and row[layout.next_obs].tolist() == [6, 7, 8]
    assert row[layout.done] == 1 and row[layout.temperature] == 0.5
    assert ReplayBuffer(1, 2, 3, 2, "cpu").row_dim == layout.width
