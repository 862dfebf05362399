"""``replay.base.draw`` and BER's S_t on it: the batches TorchRL's ``sample`` gives."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import HERReplayBuffer, LazyTensorStorage, TensorDictReplayBuffer

from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.replay import make_backward_replay, make_her_replay, make_her_reward_fn
from ber_torchrl.replay.base import _plain_draw, draw
from tests.test_ber_replay import bitflip_rows, make_ber


def _same(a: TensorDictBase, b: TensorDictBase) -> None:
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        assert torch.equal(a[key], b[key]), key


def _seeded(sample):
    """A batch from a fixed RNG state, and the next draw after it (the RNG use is the same)."""
    torch.manual_seed(3)
    return sample(), torch.rand(4)


def _buffers():
    env, rows = BitFlipEnv(4), bitflip_rows()
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=16)
    plain.extend(rows.reshape(-1))
    backward = make_backward_replay(env, 1000)  # R_b: BackStep does nothing at sample time
    backward.extend(rows)
    her = make_her_replay(env, 1000)
    her.extend(rows[0])
    return plain, backward, her


def test_draw_gives_the_batch_and_the_draws_of_the_buffers_own_sample():
    for replay in _buffers():
        for size in (1, 16, 40):
            got, after = _seeded(lambda: draw(replay, size))  # noqa: B023
            expected, expected_after = _seeded(lambda: replay.sample(size))  # noqa: B023
            _same(got, expected)
            assert torch.equal(after, expected_after)


def test_draw_of_some_keys_gives_those_entries_of_the_full_batch():
    keys = ["state", ("next", "reward"), ("collector", "mask"), "not_stored"]
    for replay in _buffers():
        got, after = _seeded(lambda: draw(replay, 16, keys))  # noqa: B023
        expected, expected_after = _seeded(lambda: replay.sample(16))  # noqa: B023
        _same(got, expected.select(*keys, "index", strict=False))
        assert torch.equal(after, expected_after)


def test_draw_leaves_a_buffer_with_its_own_sampling_to_it():
    plain, backward, her = _buffers()
    assert _plain_draw(plain) and _plain_draw(backward)
    assert _plain_draw(her)  # its _sample is the plain one, then relabel (Relabels)
    env = BitFlipEnv(4)
    torchrls = HERReplayBuffer(make_her_reward_fn(env), storage=LazyTensorStorage(10))
    assert not _plain_draw(torchrls)  # TorchRL's HER relabels inside its own _sample


def test_bers_minibatch_is_r_b_then_r_f_as_their_own_samples_give_them():
    ber = make_ber(BitFlipEnv(4), seed=5)
    ber.extend(bitflip_rows())
    ber.set_epoch(1)
    torch.manual_seed(7)
    got = ber.sample(64)
    # the same draws by hand: S_t's binomial split, then each buffer's own sample
    generator = torch.Generator().manual_seed(5)
    torch.manual_seed(7)
    k = int((torch.rand(64, generator=generator) < ber.p_backward).sum())
    assert 0 < k < 64
    parts = [ber.backward_replay.sample(k), ber.forward_replay.sample(64 - k)]
    expected = torch.cat(parts, 0)
    expected["ber", "backward"] = torch.arange(64) < k
    _same(got, expected)


def test_bers_minibatch_of_some_keys_is_those_entries_of_the_full_minibatch():
    keys = ["state", ("next", "reward")]
    replays = [make_ber(BitFlipEnv(4), seed=5), make_ber(BitFlipEnv(4), seed=5)]
    replays[1].keys = keys
    for ber in replays:
        ber.extend(bitflip_rows())
    full, some = (_seeded(lambda: ber.sample(64))[0] for ber in replays)  # noqa: B023
    _same(some, full.select(*keys, "index", ("ber", "backward")))
