"""Writes the notebooks in notebooks/ (outputs cleared). Run from the repository root:
    .venv/bin/python notebooks/make_notebooks.py
Edit the cells here, not in the .ipynb files, so the notebooks stay reviewable as code."""


import nbformat as nbf

HEAD = '''import os
from pathlib import Path

# The tests execute every notebook with DRAKE_EDDY_NOTEBOOK_SHORT=1 (short runs, small grids).
SHORT = os.environ.get("DRAKE_EDDY_NOTEBOOK_SHORT") == "1"
ROOT = Path.cwd() if (Path.cwd() / "diagrams").exists() else Path.cwd().parent
os.chdir(ROOT)
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt'''


def notebook(path, cells):
    nb = nbf.v4.new_notebook()
    nb.cells = [nbf.v4.new_markdown_cell(c) if kind == "md" else nbf.v4.new_code_cell(c) for kind, c in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbf.write(nb, path)


notebook("notebooks/fig3_continuous_vs_truth.ipynb", [
    ("md", "# The continuous-position model against the truth model (the paper's Fig. 3)\n\n"
           "Spherical components of the wrench over the polar angle theta, canonical case of physics.md "
           "section 5 (M = 200 A m^2, 10 Hz, copper r = 50 mm at rho = 500 mm); then the canonical values "
           "over frequency. The published model sets f_theta to zero; every other component agrees exactly."),
    ("code", HEAD),
    ("code", '''from drake_eddy import physics_report
from drake_eddy.physics.wrench_model import continuous_wrench

theta = np.linspace(0, np.pi, 91 if SHORT else 361)
truth = physics_report.components_over_theta(theta)
model = physics_report.components_over_theta(theta, model=continuous_wrench)
fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
for ax, name in zip(axes.ravel(), truth):
    ax.plot(np.degrees(theta), truth[name], label="truth")
    ax.plot(np.degrees(theta), model[name], "--", label="continuous")
    ax.set_title(name)
axes[0, 0].legend()
gaps = {name: float(np.max(np.abs(truth[name] - model[name]))) for name in truth}
print("largest gap per component:", {k: f"{v:.3g}" for k, v in gaps.items()})'''),
    ("code", '''from drake_eddy.physics.wrench_model import canonical_values

freqs = np.logspace(-1, 3, 50 if SHORT else 300)
values = canonical_values(0.5, 200.0, freqs, 0.05, 5.8e7)
fig, ax = plt.subplots(figsize=(7, 4))
for name in values._fields:
    ax.loglog(freqs, getattr(values, name), label=name)
ax.set_xlabel("f [Hz]")
ax.legend()
print(physics_report.format_table(physics_report.canonical_case_table()))'''),
])

notebook("notebooks/fig6_tracking_study.ipynb", [
    ("md", "# Tracking error study (the paper's Fig. 6)\n\n"
           "Six conditions, five trials (seeds) each, on the simulated rig with the ideal marker sensor: the "
           "Pham et al. baseline (three-mode allocation), the known copper sphere, and adaptive estimation "
           "for the copper and aluminium spheres, the copper cuboid and the aluminium cylinder (controller "
           "belief starts at r = 30 mm). Per trial the mean position and heading errors over the whole "
           "square (1200 s). The full study is `drake-eddy sweep` into out/fig6 (about 15 min on 2 cores); "
           "rerunning this notebook reuses finished trials."),
    ("code", HEAD),
    ("code", '''from drake_eddy.sweep import grid, run_sweep

CONDITIONS = {"Pham baseline": "SquareCopperCanonical", "known copper": "SquareCopper",
              "adaptive copper": "SquareCopperAdaptive", "adaptive aluminium": "SquareAluminiumAdaptive",
              "adaptive cuboid": "SquareCuboidAdaptive", "adaptive cylinder": "SquareCylinderAdaptive"}
seeds = [0] if SHORT else range(5)
text = "duration: 20.0" if SHORT else ""
out = Path("out/notebook_fig6_short") if SHORT else Path("out/fig6")
rows = run_sweep(grid("diagrams/square.yaml", CONDITIONS.values(), seeds, text), out, workers=2, progress=False)
failed = [r for r in rows if r["status"] != "ok"]
print(f"{len(rows)} trials, {len(failed)} failed")'''),
    ("code", '''table = []
for label, name in CONDITIONS.items():
    mine = [r for r in rows if r["scenario_name"] == name and r["status"] == "ok" and int(r["seed"]) in seeds]
    position = np.array([float(r["position_error_mean_m"]) for r in mine]) * 1e3
    heading = np.degrees([float(r["heading_error_mean_rad"]) for r in mine])
    table.append((label, len(mine), position.mean(), position.min(), position.max(),
                  heading.mean(), heading.min(), heading.max()))
print(f"{'condition':<20s} {'trials':>6s} {'position error mean (min-max) [mm]':>36s} "
      f"{'heading error mean (min-max) [deg]':>36s}")
for label, n, p, p0, p1, h, h0, h1 in table:
    print(f"{label:<20s} {n:>6d} {p:>14.3f} ({p0:.3f}-{p1:.3f}) {h:>20.3f} ({h0:.3f}-{h1:.3f})")
fig, (ax_p, ax_h) = plt.subplots(1, 2, figsize=(12, 4))
labels = [t[0] for t in table]
for ax, (mean, low, high), unit in ((ax_p, (2, 3, 4), "position error [mm]"), (ax_h, (5, 6, 7), "heading error [deg]")):
    values = np.array([[t[mean], t[low], t[high]] for t in table])
    ax.bar(labels, values[:, 0], yerr=[values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]], capsize=4)
    ax.set_ylabel(unit)
    ax.tick_params(axis="x", rotation=30)'''),
])

notebook("notebooks/fig7_loss_landscapes.ipynb", [
    ("md", "# Loss landscapes over the radius (the paper's Fig. 7)\n\n"
           "A free copper sphere (microgravity), r = 20 mm: accelerations from the truth model at random "
           "poses and commands, with noise; the acceleration loss and the force loss of the continuous model "
           "over the radius (conductivity at the truth). The acceleration loss has a single minimum at the "
           "true radius; the force loss is smallest at r -> 0, where force and mass both vanish."),
    ("code", HEAD),
    ("code", '''from drake_eddy.control.adaptive import MassModel, Samples, loss_and_gradient
from drake_eddy.physics.wrench_model import induced_dipole_wrench

rng = np.random.default_rng(0)
count = 100 if SHORT else 400
coils = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
coil = coils[rng.integers(4, size=count)]
p = np.column_stack([rng.uniform(-0.15, 0.15, count), rng.uniform(-0.1, 0.1, count), np.full(count, -0.03)])
axis, strength = rng.normal(size=(count, 3)), rng.uniform(10, 40, count)
freq, dt = np.full(count, 10.0), np.full(count, 0.2)
model = MassModel.sphere(8960.0)
mass, _ = model.diagonal(0.02)
a = induced_dipole_wrench(p - coil, axis, strength, freq, 0.02, 5.8e7) / mass
v0 = rng.normal(scale=1e-3, size=(count, 6))
samples = Samples(p, v0, v0 + a * dt[:, None] + rng.normal(scale=2e-6, size=(count, 6)) * dt[:, None], dt, coil,
                  strength, axis, freq)
radii = np.linspace(0.005, 0.06, 111 if SHORT else 441)
losses = {loss: np.array([loss_and_gradient(samples, (r, 5.8e7), model, loss=loss)[0] for r in radii])
          for loss in ("acceleration", "force")}
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for ax, (loss, values) in zip(axes, losses.items()):
    ax.semilogy(radii * 1e3, values)
    ax.axvline(20.0, ls=":", color="0.5")
    ax.set_xlabel("radius [mm]")
    ax.set_title(f"{loss} loss")
print("acceleration-loss minimum at", radii[np.argmin(losses["acceleration"])] * 1e3, "mm;",
      "force-loss minimum at", radii[np.argmin(losses["force"])] * 1e3, "mm")'''),
])

notebook("notebooks/fig1_block_u.ipynb", [
    ("md", "# The Block U (the paper's Fig. 1)\n\n"
           "The copper sphere traces the University of Utah Block U outline at constant heading, 72 minutes "
           "at 0.25 mm/s, with the continuous model and the paper's allocator (simulated rig, ideal sensor). "
           "About 2.5 minutes of wall time on 2 cores."),
    ("code", HEAD),
    ("code", '''from drake_eddy.control_stack import make_trajectory
from drake_eddy.experiment import object_track, run_experiment
from drake_eddy.scenario import load_scenario

scenario = load_scenario("diagrams/square.yaml", "BlockUCopper", "duration: 120.0" if SHORT else None)
out = Path("out/notebook_block_u")
summary = run_experiment(scenario, out, progress=False)
data = dict(np.load(out / "log.npz"))
t, xy, _ = object_track(scenario, data)
reference = make_trajectory(scenario.trajectory)
ref = reference.sample_many(np.linspace(0, reference.duration, 3000)).position
fig, ax = plt.subplots(figsize=(5, 6))
ax.plot(ref[:, 0], ref[:, 1], "--", color="0.4", label="reference")
ax.plot(xy[:, 0], xy[:, 1], color="tab:red", label="copper sphere")
ax.set_aspect("equal")
ax.legend()
print(f"{summary['sim_time_s']:.0f} s simulated in {summary['wall_time_s']:.0f} s; mean position error "
      f"{summary['tracking']['position_error_mean_m'] * 1e3:.3f} mm")'''),
])

notebook("notebooks/robustness_study.ipynb", [
    ("md", "# Robustness: which non-ideality costs how much (issue 13)\n\n"
           "The copper sphere's square (1200 s, ideal marker sensor) on the simulated rig with each non-ideality "
           "of the Realistic scenarios alone, then all together (diagrams/robustness.yaml, values and sources in "
           "drake_eddy/realism.py), three seeds each (a seed draws the rig's calibration errors and every noise), "
           "with the continuous model's allocator and with the three-mode baseline of Pham et al. Then the lens "
           "(which needs the rendered camera) in shorter rendered runs. The full study took 75 min for the 36 "
           "square trials and 30 min for the 5 rendered ones on 2 shared cores (out/robustness, its table in "
           "out/robustness/table.md, the camera's in out/robustness_camera/table.md); rerunning reuses "
           "finished trials."),
    ("code", HEAD),
    ("code", '''from drake_eddy.sweep import Trial, run_sweep

CONDITIONS = {"ideal": "RobustIdeal", "calibration errors": "RobustCalibration",
              "  of which coil gains, axes, positions": "RobustCoilErrors", "  of which drag": "RobustDragError",
              "  of which object offset": "RobustObjectOffset", "electrical": "RobustElectrical",
              "electrical, allocator unaware": "RobustElectricalUnaware", "camera timing": "RobustCamera",
              "water": "RobustWater", "all together": "RobustAll"}
ALLOCATORS = {"continuous": "", "three-mode": "controller: {allocator: canonical}\\n"}
BASELINE = ("ideal", "all together")  # the three-mode baseline's conditions (each source alone: continuous only)
if SHORT:
    CONDITIONS = {k: CONDITIONS[k] for k in BASELINE}
seeds = [0] if SHORT else range(3)
duration = "duration: 8.0\\n" if SHORT else ""
out = Path("out/notebook_robustness_short") if SHORT else Path("out/robustness")
trials = [Trial("diagrams/robustness.yaml", name, seed, text + duration) for seed in seeds
          for label, name in CONDITIONS.items() for allocator, text in ALLOCATORS.items()
          if allocator == "continuous" or label in BASELINE]
rows = run_sweep(trials, out, workers=2, progress=False)
ids = {t.id for t in trials}
rows = [r for r in rows if r["id"] in ids]
print(f"{len(rows)} trials, {sum(r['status'] != 'ok' for r in rows)} failed")'''),
    ("code", '''def stats(condition, allocator, column, scale):
    text = ALLOCATORS[allocator] + duration
    values = np.array([float(r[column]) * scale for r in rows if r["status"] == "ok"
                       and r["scenario_name"] == CONDITIONS[condition] and r["scenario_text"] == text])
    return values.mean(), values.min(), values.max()

position = {(c, a): stats(c, a, "position_error_mean_m", 1e3) for c in CONDITIONS for a in ALLOCATORS
            if a == "continuous" or c in BASELINE}
heading = {(c, a): stats(c, a, "heading_error_mean_rad", 180 / np.pi) for c in CONDITIONS for a in ALLOCATORS
           if a == "continuous" or c in BASELINE}
worst = {(c, a): stats(c, a, "position_error_max_m", 1e3) for c in CONDITIONS for a in ALLOCATORS
         if a == "continuous" or c in BASELINE}
lines = [f"seeds {', '.join(sorted({r['seed'] for r in rows}))}: mean (min-max over the seeds)", "",
         "| condition | position error mean [mm] | cost against ideal [mm] | position error max [mm] | "
         "heading error mean [deg] |", "|---|---|---|---|---|"]
for (c, a), (p, p0, p1) in position.items():
    cost = p - position[("ideal", a)][0]
    lines.append(f"| {c.strip()}, {a} | {p:.3f} ({p0:.3f}-{p1:.3f}) | {cost:+.3f} | {worst[(c, a)][0]:.3f} | "
                 f"{heading[(c, a)][0]:.3f} ({heading[(c, a)][1]:.3f}-{heading[(c, a)][2]:.3f}) |")
lines.append("")
for c in BASELINE:
    p_ratio = position[(c, "three-mode")][0] / position[(c, "continuous")][0]
    h_ratio = heading[(c, "three-mode")][0] / heading[(c, "continuous")][0]
    lines.append(f"{c}: the three-mode baseline's mean position error is {p_ratio:.2f} times the continuous "
                 f"model's, its mean heading error {h_ratio:.2f} times")
print("\\n".join(lines))
(out / "table.md").write_text("\\n".join(lines) + "\\n")  # what the README's table shows'''),
    ("code", '''fig, (ax_p, ax_h) = plt.subplots(1, 2, figsize=(13, 4.5))
labels = [f"{c}\\n({a})" if a != "continuous" else c for c, a in position]
x = np.arange(len(labels))
for ax, values, unit in ((ax_p, position, "mean position error [mm]"), (ax_h, heading, "mean heading error [deg]")):
    v = np.array(list(values.values()))
    colors = ["tab:orange" if a == "three-mode" else "tab:blue" for _, a in values]
    ax.bar(x, v[:, 0], yerr=[v[:, 0] - v[:, 1], v[:, 2] - v[:, 0]], capsize=3, color=colors)
    ax.set_ylabel(unit)
    ax.set_xticks(x, labels, rotation=35, ha="right")
ax_p.set_title("blue: continuous model, orange: three-mode baseline (mean, min-max over seeds)")
fig.tight_layout()'''),
    ("md", "## The lens: the rendered camera (shorter runs)\n\n"
           "The first 60 s of the square (on its first edge) seen through the rendered overhead camera: a pinhole "
           "camera, the Realistic lens undistorted with the calibration `drake-eddy calibrate-camera` made from "
           "synthetic chessboards (hardware/calibration/sim_realistic_camera.yaml), the same lens not calibrated, "
           "and the whole Realistic scenario with both allocators. One seed; skipped in the tests' short mode "
           "(rendering is slow; tests/test_realism.py runs the Realistic scenarios)."),
    ("code", '''LENS = "realism: {camera: {distortion: [-0.12, 0.05, 0.0005, -0.0003, 0.0]}}\\n"
CALIBRATED = "sensor: {kind: rendered, position_noise_m: 5.0e-4, rotation_noise_rad: 5.0e-3, " \\
             "calibration_file: hardware/calibration/sim_realistic_camera.yaml}\\n"
CAMERA = {"pinhole": ("SquareCopperCamera", ""), "lens, calibrated": ("SquareCopperCamera", LENS + CALIBRATED),
          "lens, not calibrated": ("SquareCopperCamera", LENS),
          "Realistic, continuous": ("SquareCopperRealistic", ""),
          "Realistic, three-mode": ("SquareCopperRealistic", "controller: {allocator: canonical}\\n")}
if SHORT:
    print("camera study skipped in the short mode")
else:
    camera_trials = {label: Trial("diagrams/square.yaml", name, 0, text + "duration: 60.0\\n")
                     for label, (name, text) in CAMERA.items()}
    camera_rows = {r["id"]: r for r in run_sweep(list(camera_trials.values()), Path("out/robustness_camera"),
                                                    workers=2, progress=False)}
    lines = ["| camera | position error mean [mm] | max [mm] | heading error mean [deg] |", "|---|---|---|---|"]
    for label, trial in camera_trials.items():
        r = camera_rows[trial.id]
        mean, worst = float(r["position_error_mean_m"]) * 1e3, float(r["position_error_max_m"]) * 1e3
        lines.append(f"| {label} | {mean:.3f} | {worst:.3f} | {np.degrees(float(r['heading_error_mean_rad'])):.3f} |")
    print("\\n".join(lines))
    Path("out/robustness_camera/table.md").write_text("\\n".join(lines) + "\\n")'''),
])
