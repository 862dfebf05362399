"""eval_every: a greedy test every N epochs, apart from training."""

import pytest

from tests.cli import metrics, train_cli

RUN = ["algo=ber", "task.n_bits=3", "epochs=10", "eval_episodes=8", "threads=1"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    plain, tested = tmp_path_factory.mktemp("plain"), tmp_path_factory.mktemp("tested")
    for run_dir, extra in ((plain, []), (tested, ["eval_every=4"])):
        result = train_cli(run_dir, *RUN, *extra, "rerun.enabled=false")
        assert result.returncode == 0, result.stderr[-2000:]
    return metrics(plain), metrics(tested)


def test_periodic_tests_leave_the_training_as_it_was(runs):
    plain, tested = runs
    assert [{k: v for k, v in row.items() if k != "test_success"} for row in tested] == plain


def test_a_test_follows_every_nth_epoch_and_the_last(runs):
    _, tested = runs
    done = [i for i, row in enumerate(tested) if row["test_success"] not in ("", "nan")]
    assert done == [3, 7, 9]
    assert all(0.0 <= float(tested[i]["test_success"]) <= 1.0 for i in done)


def test_without_eval_every_there_is_no_test_column(runs):
    plain, _ = runs
    assert "test_success" not in plain[0]
