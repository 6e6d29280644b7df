"""Sweeps: trials on processes and on a Dask LocalCluster give identical results per seed; a failing
trial is recorded, not fatal; a rerun skips finished trials."""

import pytest

from drake_eddy import cli
from drake_eddy.sweep import Trial, grid, read_results, run_sweep

SHORT = "duration: 8.0"


def by_id(rows):
    return {row["id"]: row for row in rows}


@pytest.fixture(scope="module")
def trials():
    good = grid("diagrams/square.yaml", ["SquareCopper"], [0, 1], SHORT)
    bad = Trial("diagrams/square.yaml", "NoSuchScenario", 0, SHORT)
    return good + [bad]


def test_processes_and_dask_agree_and_failures_are_recorded(trials, tmp_path):
    on_processes = by_id(run_sweep(trials, tmp_path / "processes", workers=2, progress=False))
    on_dask = by_id(run_sweep(trials, tmp_path / "dask", workers=2, dask_address="local", progress=False))
    assert set(on_processes) == set(on_dask) == {t.id for t in trials}
    bad = on_processes["NoSuchScenario-seed0-" + trials[-1].id.split("-")[-1]]
    assert bad["status"] == "error" and "no scenario named" in bad["error"]
    for trial in trials[:2]:
        a, b = on_processes[trial.id], on_dask[trial.id]
        assert a["status"] == b["status"] == "ok"
        for column in ("position_error_mean_m", "heading_error_mean_rad", "position_error_max_m",
                       "coil_switches_per_minute"):
            assert a[column] == b[column]  # bit-identical per seed
        assert float(a["coil_switches_per_minute"]) >= 0
    assert on_processes[trials[0].id]["position_error_mean_m"] != on_processes[trials[1].id]["position_error_mean_m"]


def test_rerun_skips_finished_trials(trials, tmp_path, capsys):
    out = tmp_path / "sweep"
    run_sweep(trials[:1], out, workers=1, progress=False)
    first = read_results(out / "results.csv")
    rows = run_sweep(trials[:2], out, workers=1, progress=True)
    printed = capsys.readouterr().out
    assert trials[0].id not in printed and trials[1].id in printed  # only the new trial ran
    assert by_id(rows)[trials[0].id] == first[0]
    assert cli.main(["sweep", "--scenario_names", "SquareCopper", "--seeds", "0-1", "--scenario_text", SHORT,
                     "--out", str(out), "--workers", "1"]) == 0
    assert "2 trials" in capsys.readouterr().out
