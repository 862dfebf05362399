"""P_{t,b} schedules (paper Sec. II-C and III-C) and their bad-input errors."""

import math

import pytest

from ber_torchrl.replay import Constant, ExponentialDecay, Linear, Step, make_schedule


def test_exponential_decay_is_the_papers_schedule():
    schedule = ExponentialDecay()
    for epoch in (0, 1, 100, 2500):
        assert schedule(epoch) == pytest.approx(0.5 * math.exp(-0.002 * epoch))
    assert schedule(2501) == 0.0


def test_step_is_on_for_the_first_thousand_epochs_then_off():
    schedule = make_schedule("step")
    assert [schedule(i) for i in (1, 1000, 1001, 5000)] == [1.0, 1.0, 0.0, 0.0]


def test_constant_is_the_same_at_every_epoch():
    assert {Constant(0.3)(i) for i in range(0, 10_000, 997)} == {0.3}


def test_linear_interpolates_then_holds_its_end_value():
    schedule = Linear(p0=0.5, p_end=0.1, horizon=100)
    assert schedule(0) == 0.5
    assert schedule(50) == pytest.approx(0.3)
    assert schedule(100) == schedule(10**6) == pytest.approx(0.1)


def test_make_schedule_passes_its_keys_to_the_schedule():
    assert make_schedule("exponential", p0=0.2, rate=0.0, horizon=3)(3) == 0.2


@pytest.mark.parametrize(
    ("name", "kwargs", "key"),
    [
        ("exponential", {"p0": 1.5}, "p0"),
        ("step", {"p0": -0.1}, "p0"),
        ("constant", {"p": float("nan")}, "p"),
        ("linear", {"p_end": 2.0}, "p_end"),
    ],
)
def test_probability_outside_unit_interval_is_an_error_naming_the_key(name, kwargs, key):
    with pytest.raises(ValueError, match=repr(key)):
        make_schedule(name, **kwargs)


@pytest.mark.parametrize("name", ["exponential", "step", "linear"])
def test_negative_horizon_is_an_error_naming_the_key(name):
    with pytest.raises(ValueError, match="'horizon'"):
        make_schedule(name, horizon=-1)


def test_unknown_schedule_name_is_an_error_naming_it():
    with pytest.raises(ValueError, match="'cosine'"):
        make_schedule("cosine")


def test_unknown_schedule_key_is_an_error_naming_it():
    with pytest.raises(ValueError, match="'decay'"):
        make_schedule("exponential", decay=0.1)


def test_negative_epoch_is_an_error_naming_it():
    with pytest.raises(ValueError, match="epoch"):
        Step()(-1)
