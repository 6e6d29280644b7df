"""Sweeps: trials on processes and on a Dask LocalCluster give identical results per seed; a failing
trial is recorded, not fatal; a rerun skips finished trials."""

import numpy as np
import pytest

from drake_eddy import cli
from drake_eddy.sweep import Trial, condition_table, grid, read_results, run_sweep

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
    printed = capsys.readouterr().out
    assert "2 trials" in printed and "| SquareCopper | 2 |" in printed  # and the table per scenario


def test_a_trial_recorded_by_other_code_runs_again(trials, tmp_path, capsys):
    """A rerun keeps a finished trial only when the same code recorded it (the code_commit column): rows
    from another commit, or from a CSV written before the column, run again and are replaced."""
    import csv

    from drake_eddy.provenance import code_version
    from drake_eddy.sweep import COLUMNS

    out = tmp_path / "sweep"
    (row,) = run_sweep(trials[:1], out, workers=1, progress=False)
    assert row["code_commit"] == (code_version()["commit"] or "")
    if not row["code_commit"]:
        pytest.skip("outside a git checkout every finished trial is kept")
    with (out / "results.csv").open("w", newline="") as f:  # as if an older commit had recorded it
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerow({**row, "code_commit": "0" * 40, "position_error_mean_m": "1.0"})
    capsys.readouterr()
    (rerun,) = run_sweep(trials[:1], out, workers=1, progress=True)
    printed = capsys.readouterr().out
    assert "1 trials recorded by other code run again" in printed and trials[0].id in printed
    assert rerun["code_commit"] == row["code_commit"] and rerun["position_error_mean_m"] == row["position_error_mean_m"]
    assert len(read_results(out / "results.csv")) == 1  # replaced, not added
    assert run_sweep(trials[:1], out, workers=1, progress=False) == [rerun]  # now it is kept


def test_condition_table_of_known_rows():
    """Per scenario the mean and min-max over its ok trials; failed trials and empty cells left out."""
    def row(name, seed, position_mm, heading_deg, status="ok", radius=""):
        return {"scenario_name": name, "seed": str(seed), "status": status,
                "position_error_mean_m": str(position_mm * 1e-3), "position_error_max_m": str(4 * position_mm * 1e-3),
                "heading_error_mean_rad": str(np.radians(heading_deg)), "coil_switches_per_minute": "2.0",
                "radius_error_final": radius, "conductivity_error_final": ""}

    rows = [row("B", 0, 0.1, 0.02), row("A", 0, 1.0, 0.5, radius="-0.01"), row("B", 1, 0.3, 0.04),
            row("A", 1, 2.0, 0.7, radius="0.03"), row("B", 2, 9.0, 9.0, status="error")]
    lines = condition_table(rows).splitlines()
    assert len(lines) == 4 and lines[2].startswith("| B |") and lines[3].startswith("| A |")
    b = [cell.strip() for cell in lines[2].split("|")[1:-1]]
    assert b == ["B", "2", "0.200 (0.100-0.300)", "0.030 (0.020-0.040)", "0.800", "2.0", "", ""]
    a = [cell.strip() for cell in lines[3].split("|")[1:-1]]
    assert a[2:5] == ["1.500 (1.000-2.000)", "0.600 (0.500-0.700)", "6.000"] and a[6] == "2.00 %"
    assert condition_table([row("C", 0, 1.0, 1.0, status="error")]).count("\n") == 1  # the header only
