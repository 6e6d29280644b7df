"""Sweeps: a grid of scenarios x seeds run as independent trials, collected in one CSV.

``run_sweep(trials, out_dir)`` runs every Trial through a concurrent.futures process pool (default) or,
with ``dask_address``, on a Dask distributed cluster ("local" starts a LocalCluster), writing each
trial's run folder under ``out_dir/trials/<id>`` and one row per trial to ``out_dir/results.csv`` as the
trials finish. A trial that raises is recorded with its error (status "error") and does not stop the
sweep; a rerun skips the trials already recorded as "ok" by the same code (the ``code_commit`` column,
provenance.code_version's commit: a trial recorded by other code, or by a CSV without the column, runs
again). The effective scenario of a trial is its
scenario with ``seed`` (and the optional ``scenario_text``) applied, so a trial's result depends only
on its definition: the same on processes and on Dask.
"""

import csv
import hashlib
import math
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

COLUMNS = ("id", "scenario_file", "scenario_name", "seed", "scenario_text", "status", "error",
           "position_error_mean_m", "position_error_rms_m", "position_error_max_m", "heading_error_mean_rad",
           "heading_error_max_rad", "coil_switches_per_minute", "radius_final_m", "sim_time_s", "wall_time_s",
           "position_error_final_m", "orientation_error_mean_rad", "orientation_error_final_rad",
           "radius_error_final", "time_to_2pct_s", "conductivity_final", "conductivity_error_final",
           "conductivity_time_to_2pct_s", "code_commit")
"""The results.csv columns: the trial, its status, the summary's tracking errors and, with adaptive
estimation, the estimate's (analysis.estimate_summary; empty where a run has none, "" for None), and the
code that ran it (provenance.code_version's commit; "" outside a git checkout)."""
ESTIMATE_COLUMNS = ("radius_final_m", "radius_error_final", "time_to_2pct_s", "conductivity_final",
                    "conductivity_error_final", "conductivity_time_to_2pct_s")


@dataclass(frozen=True)
class Trial:
    """One trial: ``scenario_name`` of ``scenario_file`` with ``seed`` and optional YAML ``scenario_text``."""
    scenario_file: str
    scenario_name: str
    seed: int
    scenario_text: str = ""

    @property
    def id(self):
        suffix = f"-{hashlib.sha1(self.scenario_text.encode()).hexdigest()[:8]}" if self.scenario_text else ""
        return f"{self.scenario_name}-seed{self.seed}{suffix}"


def grid(scenario_file, scenario_names, seeds, scenario_text=""):
    """The Trials of every scenario name x seed."""
    return [Trial(str(scenario_file), name, int(seed), scenario_text) for name in scenario_names for seed in seeds]


def run_trial(trial, out_dir):
    """Runs one trial (in the worker) and returns its CSV row; an exception becomes an "error" row."""
    from drake_eddy.experiment import run_experiment
    from drake_eddy.scenario import load_scenario

    row = {**asdict(trial), "id": trial.id, "status": "ok", "error": ""}
    start = time.perf_counter()
    try:
        text = f"seed: {trial.seed}\n" + (trial.scenario_text or "")
        scenario = load_scenario(trial.scenario_file, trial.scenario_name, text)
        summary = run_experiment(scenario, Path(out_dir) / "trials" / trial.id, progress=False)
        row.update(summary.get("tracking", {}))
        estimate = summary.get("estimate", {})
        row.update({key: "" if estimate.get(key) is None else estimate[key] for key in ESTIMATE_COLUMNS})
        row["sim_time_s"] = summary["sim_time_s"]
        row["code_commit"] = summary["code"]["commit"] or ""  # the code that ran it (provenance.code_version)
    except Exception as e:  # noqa: BLE001 (a failed trial is recorded, not fatal)
        row["status"], row["error"] = "error", f"{type(e).__name__}: {e} | {traceback.format_exc(limit=2)!r}"
    row["wall_time_s"] = time.perf_counter() - start
    return {key: row.get(key, "") for key in COLUMNS}


def read_results(path):
    """The rows (dicts of strings) of a results CSV; [] if it does not exist."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def reusable(row, commit):
    """A results.csv row a rerun keeps: recorded "ok" by the code of ``commit`` (code_version's; None
    outside a git checkout, where any "ok" row is kept)."""
    return row["status"] == "ok" and (commit is None or row.get("code_commit") == commit)


def run_sweep(trials, out_dir, workers=2, dask_address=None, progress=True):
    """Runs the trials not yet recorded as "ok" by this code in ``out_dir/results.csv`` and appends their
    rows (a trial recorded by other code runs again, and its row is replaced). Returns all rows (earlier ones
    included)."""
    from drake_eddy.provenance import code_version

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    commit = code_version()["commit"]
    earlier = read_results(results)
    kept = [row for row in earlier if reusable(row, commit)]
    done = {row["id"] for row in kept}
    todo = [t for t in trials if t.id not in done]
    stale = sorted({row["id"] for row in earlier if row["status"] == "ok" and row["id"] not in done}
                   & {t.id for t in trials})
    if stale and progress:
        print(f"{len(stale)} trials recorded by other code run again (this is "
              f"{'commit ' + commit[:12] if commit else 'unknown code'}): {', '.join(stale[:5])}"
              + (", ..." if len(stale) > 5 else ""), flush=True)
    with results.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(kept)
        f.flush()

        def record(row):
            writer.writerow(row)
            f.flush()
            if progress:
                print(f"[{len(kept) + record.count + 1}/{len(kept) + len(todo)}] {row['id']}: {row['status']}"
                      + (f" ({row['error'][:80]})" if row["status"] != "ok" else
                         f", position error mean {float(row['position_error_mean_m'] or 'nan') * 1e3:.3f} mm"),
                      flush=True)
            record.count += 1

        record.count = 0
        if dask_address is not None:
            _run_dask(todo, out, dask_address, workers, record)
        else:
            _run_processes(todo, out, workers, record)
    return read_results(results)


def _run_processes(trials, out, workers, record):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # Spawned, not forked, workers: the parent may hold Drake or Meshcat threads.
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(run_trial, t, str(out)) for t in trials]):
            record(future.result())


def _run_dask(trials, out, address, workers, record):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True) if address == "local" else None
    client = Client(cluster if cluster is not None else address)
    try:
        futures = [client.submit(run_trial, t, str(out), pure=False) for t in trials]
        for future in as_completed(futures):
            record(future.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def condition_table(rows):
    """A Markdown table of the "ok" rows per scenario (in the order they first appear): the trials, the mean
    position and heading errors (mean over the trials and their min-max), the largest position error and
    the coil switches a minute (means over the trials), and, for runs with an estimate, the final radius
    and conductivity errors (mean of their magnitudes). Empty cells where a column has no value."""
    names = list(dict.fromkeys(row["scenario_name"] for row in rows if row["status"] == "ok"))
    lines = ["| scenario | trials | position error mean [mm] (min-max) | heading error mean [deg] (min-max) "
             "| largest position error [mm] | coil switches /min | radius error final | conductivity error final |",
             "|---|---|---|---|---|---|---|---|"]

    def values(mine, key, scale=1.0):
        return [float(r[key]) * scale for r in mine if r.get(key, "") not in ("", None)]

    def spread(v, digits):
        return f"{sum(v) / len(v):.{digits}f} ({min(v):.{digits}f}-{max(v):.{digits}f})" if v else ""

    def mean(v, fmt):
        return format(sum(v) / len(v), fmt) if v else ""

    for name in names:
        mine = [r for r in rows if r["scenario_name"] == name and r["status"] == "ok"]
        heading = values(mine, "heading_error_mean_rad", math.degrees(1.0))
        radius = [abs(v) for v in values(mine, "radius_error_final", 100.0)]
        conductivity = [abs(v) for v in values(mine, "conductivity_error_final", 100.0)]
        lines.append(f"| {name} | {len(mine)} | {spread(values(mine, 'position_error_mean_m', 1e3), 3)} "
                     f"| {spread(heading, 3)} | {mean(values(mine, 'position_error_max_m', 1e3), '.3f')} "
                     f"| {mean(values(mine, 'coil_switches_per_minute'), '.1f')} "
                     f"| {mean(radius, '.2f') + ' %' if radius else ''} "
                     f"| {mean(conductivity, '.2f') + ' %' if conductivity else ''} |")
    return "\n".join(lines)
