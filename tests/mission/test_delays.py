"""The seeded delays (mission.delays): numpy's generator per message, and the same numbers for many at once."""

import random

import numpy as np
import pytest

from mission.delays import delay_steps, delay_steps_many


def test_many_keys_at_once_give_numpys_delay_for_each():
    rng = random.Random(9)
    for _ in range(300):
        seed = rng.choice([0, 1, 7, 42, rng.randrange(2**32), rng.randrange(2**40), rng.randrange(2**64)])
        d_max = rng.choice([1, 2, 3, 5, 10, rng.randrange(1, 2**31), 2**32 - 2])  # large ones: Lemire rejects often
        senders, receivers = [rng.randrange(300) for _ in range(100)], [rng.randrange(300) for _ in range(100)]
        steps = [rng.choice([0, rng.randrange(5000), rng.randrange(2**32), rng.randrange(2**34)]) for _ in range(100)]
        expected = [int(np.random.default_rng([seed, 1, s, r, k]).integers(0, d_max + 1))
                    for s, r, k in zip(senders, receivers, steps)]
        assert delay_steps_many(seed, senders, receivers, steps, d_max).tolist() == expected
        assert [delay_steps(seed, s, r, k, d_max) for s, r, k in zip(senders, receivers, steps)] == expected


def test_arrays_broadcast_and_bad_keys_are_refused():
    for n in (4, 20):  # drawn one by one below 16 keys, as arrays from 16 on
        table = delay_steps_many(3, np.arange(n)[:, None], np.arange(n)[None, :], 17, 2)
        assert table.shape == (n, n)
        assert all(table[s, r] == delay_steps(3, s, r, 17, 2) for s in range(n) for r in range(n))
    assert delay_steps_many(3, [], [], [], 2).shape == (0,)
    assert not delay_steps_many(3, [1, 2], [0, 0], 5, 0).any()
    with pytest.raises(ValueError):
        delay_steps_many(3, [1], [-1], 5, 2)
    with pytest.raises(ValueError):
        delay_steps_many(3, [1], [0], 5, -1)


def test_delay_draws_give_the_delay_of_each_key_in_any_order():
    from mission.delays import DelayDraws
    draws = DelayDraws(seed=11, receiver=3, senders=7, max_delay_steps=2, block_steps=4)
    rng = np.random.default_rng(0)
    senders = rng.integers(0, 7, 300).tolist()
    steps = rng.integers(0, 40, 300).tolist()  # out of order, back and forth across blocks
    assert draws.delays(senders, steps) == [delay_steps(11, s, 3, k, 2) for s, k in zip(senders, steps)]
    with pytest.raises(IndexError, match="sender 7"):
        draws.delays([7], [5])
    with pytest.raises(ValueError, match="senders"):
        DelayDraws(seed=1, receiver=0, senders=0, max_delay_steps=2)
