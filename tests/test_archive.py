"""Archived runs (config, metrics, summary, final policy) stand in for the runs themselves."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from ber_torchrl.archive import archive_runs, main
from ber_torchrl.evaluation.runs import check_run_dir, load_run, read_summary
from ber_torchrl.evaluation.study import evaluate_runs
from ber_torchrl.report.robotics import sb3
from tests.test_evaluate import DAMAGED_FILES, NEAR, copy_run, train_run

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, config_factory):
    root = tmp_path_factory.mktemp("sweep")
    for algo in ("ber", "ppo"):
        train_run(
            root / "fixed_target" / algo, config_factory, "task=fixed_target", NEAR, f"algo={algo}"
        )
    return root


@pytest.fixture(scope="module")
def archive(sweep, tmp_path_factory):
    into = tmp_path_factory.mktemp("archive")
    archive_runs([sweep], into)
    return into


def _per_target(directory):
    with open(directory / "per_target.csv", newline="") as file:
        return [{k: v for k, v in row.items() if k != "run"} for row in csv.DictReader(file)]


def test_an_archive_keeps_the_sweeps_layout_and_no_checkpoint(archive):
    for algo in ("ber", "ppo"):
        files = sorted(p.name for p in (archive / "fixed_target" / algo).iterdir())
        assert files == ["config.yaml", "metrics.csv", "origin.json", "policy.pt", "summary.json"]


def test_an_archived_run_gives_the_runs_own_test_figures(sweep, archive, tmp_path):
    evaluate_runs([sweep], tmp_path / "from_runs", targets=4, seed=1, planner=False)
    evaluate_runs([archive], tmp_path / "from_archive", targets=4, seed=1, planner=False)
    from_runs, from_archive = (
        _per_target(tmp_path / "from_runs"),
        _per_target(tmp_path / "from_archive"),
    )
    assert len(from_runs) == 8 and from_archive == from_runs


def test_archiving_again_leaves_archived_runs_as_they_are(sweep, archive):
    policy = archive / "fixed_target" / "ber" / "policy.pt"
    before = policy.stat().st_mtime_ns
    assert archive_runs([sweep], archive) == []
    assert policy.stat().st_mtime_ns == before


def test_an_unfinished_run_is_left_out_with_a_note(sweep, tmp_path, capsys):
    unfinished = sweep.parent / "with_unfinished"
    (unfinished / "going").mkdir(parents=True)
    (unfinished / "going" / "config.yaml").write_text("task: {name: fixed_target}\n")
    shutil.copytree(sweep / "fixed_target" / "ber", unfinished / "done")
    assert main([str(unfinished), "--into", str(tmp_path / "a")]) == 0
    assert "going: not finished, left out" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["done"]


def test_a_damaged_summary_archives_no_run(sweep, tmp_path, capsys):
    folder = tmp_path / "sweep"
    copy_run(sweep / "fixed_target" / "ber", folder / "good")
    damaged = copy_run(sweep / "fixed_target" / "ppo", folder / "zz_damaged")  # checked last
    summary = json.loads((damaged / "summary.json").read_text())
    del summary["env_steps"]
    (damaged / "summary.json").write_text(json.dumps(summary))
    assert main([str(folder), "--into", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"error: {damaged}/summary.json: env_steps is missing; "
        "the run's summary is damaged — rerun or remove it\n"
    )
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize("kind", DAMAGED_FILES)
def test_a_damaged_run_file_archives_no_run(sweep, tmp_path, capsys, kind):
    damage, says = DAMAGED_FILES[kind]
    folder = tmp_path / "sweep"
    copy_run(sweep / "fixed_target" / "ber", folder / "good")
    damaged = copy_run(sweep / "fixed_target" / "ppo", folder / "zz_damaged")  # read last
    damage(damaged)
    assert main([str(folder), "--into", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {damaged}/{says}") and err.count("\n") == 1
    assert not (tmp_path / "a").exists()


@pytest.mark.slow  # 21 s on 2 loaded cores: out of the fast lane
def test_every_archived_run_in_the_repository_passes_the_checks():
    """Archived by older versions too: each loads for evaluate and for report. The collapse
    study's branches (its screens too) keep no networks, only what its tables read: they load
    for report. SB3's reference runs (episodes.csv) load for report robotics."""
    runs = sorted(path.parent for path in (ROOT / "docs" / "results").rglob("summary.json"))
    assert len(runs) >= 40
    kept_branches = ROOT / "docs" / "results" / "snake" / "collapse"
    for run in runs:
        if (run / "episodes.csv").is_file():
            episodes = json.loads((run / "summary.json").read_text())["episodes"]
            assert len(sb3(run).successes) == episodes
            continue
        if not run.is_relative_to(kept_branches):
            check_run_dir(run)  # evaluate's and archive's check
        assert load_run(run).summary == read_summary(run)  # report's loader


def test_a_run_of_any_task_archives(tmp_path, config_factory):
    run = train_run(tmp_path / "bitflip", config_factory, "task=bitflip", "task.n_bits=4")
    assert archive_runs([run], tmp_path / "archive") == [tmp_path / "archive" / "bitflip"]
    assert (tmp_path / "archive" / "bitflip" / "policy.pt").is_file()
