"""The paper's design studies in six degrees of freedom (issue 14, point 5), on the microgravity scenarios.

- ``landscape``: the paper's Fig. 7 from 6-DOF data. A closed-loop run of the turning path with the
  object known (MicrogravityAdaptive's aluminium sphere, the controller believing the truth) records what
  the online estimator records (systems.spatial_adaptive_estimator: poses at their capture times and the
  realised dipoles, every coil period); every window of the whole run is one sample of a batch
  (control.spatial_adaptive.spatial_window_samples). Over the radius: the acceleration and the force loss
  at the true conductivity, and profiled (each radius at its best conductivity); then the batch
  identification of (r, sigma) from the controller's initial belief with each loss
  (control.adaptive.identify_batch).
- ``adaptation``: online adaptation on MicrogravityAdaptive over solver (METHODS) x mini-batch (BATCHES:
  the number of windows each step fits; "full": every window since the start) x pose noise
  (NOISE_LEVELS), each a trial of the sweep runner (drake_eddy.sweep: processes or Dask).
- ``radius_step``: the same solvers and mini-batches on MicrogravityRadiusStep (20 -> 15 mm at 70 s).

Per trial: the final relative errors of radius and conductivity, the times after which each stays
within 2% (from the start, or from the step), and the tracking errors (mean position and orientation
error over the run). ``python -m drake_eddy.studies {landscape,adaptation,radius_step,all} --out DIR``
runs them and prints the tables (README "Microgravity"); notebooks/microgravity_studies.ipynb plots them.
"""

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_eddy.sweep import Trial, run_sweep

MICROGRAVITY = "diagrams/microgravity.yaml"
METHODS = ("gradient", "momentum", "gauss_newton", "newton")
"""The solvers (control.adaptive.online_step): projected gradient with backtracking (the paper's), heavy
ball, Gauss-Newton, Newton."""
BATCHES = (1, 5, 25, 100, "full")
"""Mini-batch sizes: windows per step; "full" every window since the start (the batch, online)."""
NOISE_LEVELS = {"none": (0.0, 0.0), "0.2 mm / 2 mrad": (2.0e-4, 2.0e-3), "2 mm / 20 mrad": (2.0e-3, 2.0e-2)}
"""Pose-noise levels: label -> (position noise [m], rotation noise [rad]) of the ideal pose sensor."""
NOMINAL_NOISE = "0.2 mm / 2 mrad"
"""The shipped scenarios' sensor noise."""
PAPER_CHOICE = ("gradient", 25)
"""The paper's online estimator: 25 samples, one projected-gradient step per control step."""


@dataclass(frozen=True)
class Condition:
    """One cell of a study: ``method``, ``batch`` (an int or "full") and the ``noise`` label."""
    method: str
    batch: object
    noise: str


def full_window(scenario):
    """The window count that covers the whole of ``scenario``'s run: every window of 2 baseline s,
    ``stride`` s apart, that ends by ``duration``."""
    a = scenario.controller.adaptive
    return max(1, int(math.floor((scenario.duration - 2.0 * a.baseline) / a.stride + 1e-9)) + 1)


def condition_text(condition, full):
    """The scenario text of ``condition`` (``full``: the window count of the "full" batch)."""
    window = full if condition.batch == "full" else int(condition.batch)
    position, rotation = NOISE_LEVELS[condition.noise]
    return (f"controller: {{adaptive: {{method: {condition.method}, window: {window}}}}}\n"
            f"sensor: {{position_noise_m: {position!r}, rotation_noise_rad: {rotation!r}}}\n")


def study_trials(scenario_name, methods=METHODS, batches=BATCHES, noises=(NOMINAL_NOISE,), seeds=(0,),
                 scenario_text="", scenario_file=MICROGRAVITY):
    """{Trial: Condition} for every method x batch x noise x seed on ``scenario_name`` (``scenario_text``
    applied first, e.g. a shorter duration)."""
    from drake_eddy.scenario import load_scenario

    full = full_window(load_scenario(scenario_file, scenario_name, scenario_text or None))
    trials = {}
    for noise in noises:
        for method in methods:
            for batch in batches:
                condition = Condition(method, batch, noise)
                text = (scenario_text + "\n" if scenario_text else "") + condition_text(condition, full)
                for seed in seeds:
                    trials[Trial(scenario_file, scenario_name, int(seed), text)] = condition
    return trials


def run_study(trials, out_dir, workers=2, dask_address=None, progress=True):
    """Runs the ``trials`` ({Trial: Condition}) with the sweep runner into ``out_dir`` (finished trials are
    reused) and returns {Condition: [row, ...]} of their results.csv rows (status "ok" only)."""
    rows = {row["id"]: row for row in run_sweep(list(trials), out_dir, workers, dask_address, progress)}
    results = {}
    for trial, condition in trials.items():
        row = rows.get(trial.id)
        if row is not None and row["status"] == "ok":
            results.setdefault(condition, []).append(row)
    return results


def _number(value):
    return math.inf if value in ("", None) else float(value)


def condition_metrics(rows):
    """Means over a condition's trials (rows of results.csv): radius and conductivity final relative
    errors (|.|), their times to stay within 2% [s] (inf if one trial never settles), the larger of the
    two (``settled_s``), mean position error [m] and mean orientation error [rad]."""
    def mean(key, absolute=False):
        values = np.array([_number(r[key]) for r in rows])
        return float(np.mean(np.abs(values) if absolute else values))

    radius, conductivity = mean("time_to_2pct_s"), mean("conductivity_time_to_2pct_s")
    return {"radius_error": mean("radius_error_final", True),
            "conductivity_error": mean("conductivity_error_final", True),
            "radius_time_s": radius, "conductivity_time_s": conductivity, "settled_s": max(radius, conductivity),
            "position_error_m": mean("position_error_mean_m"),
            "orientation_error_rad": mean("orientation_error_mean_rad"), "trials": len(rows)}


def ranking(results):
    """The conditions of ``results`` ({Condition: rows}) best first: earliest time after which radius and
    conductivity both stay within 2%, then the smaller final errors."""
    metrics = {c: condition_metrics(rows) for c, rows in results.items()}
    return sorted(metrics, key=lambda c: (metrics[c]["settled_s"], metrics[c]["radius_error"]
                                          + metrics[c]["conductivity_error"])), metrics


def verdict(results):
    """One line per noise level: the best condition (``ranking``) and where the paper's choice ranks."""
    lines = []
    for noise in NOISE_LEVELS:
        order, metrics = ranking({c: rows for c, rows in results.items() if c.noise == noise})
        if not order:
            continue
        cells = [(c.method, c.batch) for c in order]
        paper = cells.index(PAPER_CHOICE) + 1 if PAPER_CHOICE in cells else None
        if not np.isfinite(metrics[order[0]]["settled_s"]):
            lines.append(f"{noise}: no condition keeps both within 2% to the end")
            continue
        lines.append(f"{noise}: best {order[0].method} x {order[0].batch}; the paper's {PAPER_CHOICE[0]} x "
                     f"{PAPER_CHOICE[1]} ranks {paper} of {len(order)}")
    return "\n".join(lines)


def _seconds(value):
    return "never" if not np.isfinite(value) else f"{value:.0f}"


def study_table(results, noise=None):
    """A Markdown table of ``results`` (one noise level if given): per condition the final errors, the
    times to 2% and the tracking errors."""
    order, metrics = ranking(results)
    lines = ["| solver | mini-batch | pose noise | radius error | conductivity error | radius within 2% from "
             "| conductivity within 2% from | position error mean | orientation error mean |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in sorted(order, key=lambda c: (list(NOISE_LEVELS).index(c.noise), METHODS.index(c.method),
                                          BATCHES.index(c.batch))):
        if noise is not None and c.noise != noise:
            continue
        m = metrics[c]
        lines.append(f"| {c.method} | {c.batch} | {c.noise} | {m['radius_error'] * 100:.2f}% | "
                     f"{m['conductivity_error'] * 100:.2f}% | {_seconds(m['radius_time_s'])} s | "
                     f"{_seconds(m['conductivity_time_s'])} s | {m['position_error_m'] * 1e3:.2f} mm | "
                     f"{np.degrees(m['orientation_error_rad']):.2f} deg |")
    return "\n".join(lines)


# --- the paper's Fig. 7 in six degrees of freedom -----------------------------------------------------


def landscape_scenario(duration=None):
    """MicrogravityAdaptive with the object known (the controller and the estimator's bounds at the
    truth: nothing is learnt) and the estimator recording every window of the run."""
    from drake_eddy.rig import object_parameters
    from drake_eddy.scenario import load_scenario

    text = f"duration: {duration!r}" if duration is not None else None
    scenario = load_scenario(MICROGRAVITY, "MicrogravityAdaptive", text)
    radius, conductivity = object_parameters(scenario)
    window = full_window(scenario)
    return load_scenario(MICROGRAVITY, "MicrogravityAdaptive", (text + "\n" if text else "") + (
        f"controller: {{radius: {radius!r}, conductivity: {conductivity!r}, adaptive: {{window: {window}, "
        f"radius_bounds: [{radius!r}, {radius!r}], conductivity_bounds: [{conductivity!r}, {conductivity!r}]}}}}"))


def record_windows(scenario):
    """Simulates ``scenario`` (closed loop, the 6-DOF stack with an adaptive estimator) and returns
    (WindowSamples of every window its estimator recorded, the estimator's loss weights (6,))."""
    from pydrake.systems.analysis import Simulator

    from drake_eddy.control.spatial_adaptive import RECORD_TIME, spatial_window_samples
    from drake_eddy.experiment import BuildExperiment, set_initial_conditions

    experiment = BuildExperiment(scenario)
    simulator = Simulator(experiment.diagram)
    set_initial_conditions(experiment.sim_station, simulator.get_mutable_context(), scenario)
    simulator.AdvanceTo(scenario.duration)
    estimator = experiment.stack.GetSubsystemByName("adaptive_estimator")
    records = estimator.records(estimator.GetMyContextFromRoot(simulator.get_context()))
    records = records[records[:, RECORD_TIME] > 0]
    a, period = scenario.controller.adaptive, scenario.rig.coil_period
    samples = spatial_window_samples(records, len(scenario.rig.coils), full_window(scenario),
                                     max(1, round(a.baseline / period)), max(1, round(a.stride / period)))
    return samples, estimator_weights(scenario)


def estimator_weights(scenario):
    """The 6-DOF estimator's loss weights (6,) for ``scenario`` (control.spatial_adaptive)."""
    from drake_eddy.control.spatial_adaptive import spatial_adaptive_weights

    s = scenario.sensor
    return spatial_adaptive_weights(s.position_noise_m, s.rotation_noise_rad, scenario.controller.adaptive.baseline)


def loss_landscape(samples, density, conductivity, weights, initial, radii=None):
    """The paper's Fig. 7 on ``samples`` (WindowSamples [alpha; a]) of a sphere of known ``density``
    [kg/m^3]: {"radii" (R,), per loss "acceleration"/"force": "at_truth" (R,) the mean weighted loss at the
    true ``conductivity``, "profiled" (R,) its minimum over the conductivity (each radius at the best
    sigma within the bounds, by identify_batch with the radius held), "batch" the (r, sigma) of
    identify_batch from ``initial``}. The force loss is weighted by the acceleration ``weights`` (6,) over
    the squared mass diagonal of the initial belief (so both losses weigh the components alike)."""
    from drake_eddy.control.adaptive import Bounds, identify_batch, loss_and_gradient
    from drake_eddy.physics.mass_model import MassModel

    model, bounds = MassModel.sphere(density), Bounds()
    radii = np.linspace(0.005, 0.06, 221) if radii is None else np.asarray(radii, dtype=float)
    mass, _ = model.diagonal(initial[0])
    loss_weights = {"acceleration": np.asarray(weights, float), "force": np.asarray(weights, float) / mass**2}
    out = {"radii": radii}
    for loss, q in loss_weights.items():
        def value(params, loss=loss, q=q):
            return loss_and_gradient(samples, params, model, q, loss)[0]

        at_truth = np.array([value((r, conductivity)) for r in radii])
        held = [Bounds((r, r), bounds.conductivity) for r in radii]  # the best sigma at each radius
        profiled = np.array([value(identify_batch(samples, (b.radius[0], conductivity), model, b, q, loss))
                             for b in held])
        out[loss] = {"at_truth": at_truth, "profiled": profiled,
                     "batch": identify_batch(samples, initial, model, bounds, q, loss)}
    return out


def local_minima(values):
    """Indices of the strict interior local minima of a 1-D array."""
    v = np.asarray(values, dtype=float)
    return np.flatnonzero((v[1:-1] < v[:-2]) & (v[1:-1] < v[2:])) + 1


def landscape_table(result, radius, conductivity):
    """A Markdown table of a loss_landscape ``result`` against the true ``radius`` and ``conductivity``."""
    radii = result["radii"]
    lines = ["| loss | minima over r (sigma true) | minimum over r (sigma profiled) | batch estimate (r, sigma) |",
             "|---|---|---|---|"]
    for loss in ("acceleration", "force"):
        part = result[loss]
        minima = ", ".join(f"{radii[i] * 1e3:.2f} mm" for i in local_minima(part["at_truth"])) or "none inside"
        where = radii[np.argmin(part["at_truth"])] * 1e3
        profiled = radii[np.argmin(part["profiled"])] * 1e3
        r, sigma = part["batch"]
        lines.append(f"| {loss} | {minima} (smallest at {where:.2f} mm) | {profiled:.2f} mm | {r * 1e3:.2f} mm "
                     f"({(r / radius - 1) * 100:+.1f}%), {sigma:.3g} S/m ({(sigma / conductivity - 1) * 100:+.1f}%) |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m drake_eddy.studies", description=__doc__.split("\n")[0])
    parser.add_argument("study", choices=("landscape", "adaptation", "radius_step", "all"))
    parser.add_argument("--out", default="out/microgravity_study", help="(default: %(default)s)")
    parser.add_argument("--workers", type=int, default=2, help="(default: %(default)s)")
    parser.add_argument("--dask", default=None, help="a Dask scheduler address, or 'local'")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (default: %(default)s)")
    parser.add_argument("--scenario_text", default="", help="YAML applied to every trial (e.g. a duration)")
    args = parser.parse_args(argv)
    out, seeds = Path(args.out), [int(s) for s in args.seeds.split(",")]
    if args.study in ("landscape", "all"):
        from drake_eddy.rig import object_parameters

        scenario = landscape_scenario()
        samples, weights = record_windows(scenario)
        radius, conductivity = object_parameters(scenario)
        result = loss_landscape(samples, 2700.0, conductivity, weights, (0.03, 5.8e7))
        print(f"Fig. 7 in 6-DOF: {len(samples)} windows of MicrogravityAdaptive's {scenario.duration:g} s, "
              "object known\n" + landscape_table(result, radius, conductivity))
    if args.study in ("adaptation", "all"):
        trials = study_trials("MicrogravityAdaptive", noises=tuple(NOISE_LEVELS), seeds=seeds,
                              scenario_text=args.scenario_text)
        results = run_study(trials, out / "adaptation", args.workers, args.dask)
        print("online adaptation (MicrogravityAdaptive)\n" + study_table(results))
        print(verdict(results))
    if args.study in ("radius_step", "all"):
        trials = study_trials("MicrogravityRadiusStep", seeds=seeds, scenario_text=args.scenario_text)
        results = run_study(trials, out / "radius_step", args.workers, args.dask)
        print("radius step (MicrogravityRadiusStep, times from the step)\n" + study_table(results))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
