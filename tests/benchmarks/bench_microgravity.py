"""Microgravity benchmark (`make bench`, issue 14): every scenario of diagrams/microgravity.yaml at its full
length against the issue's targets, the targets again for other objects, spin axes and starts than the
shipped ones, and the coil-layout study. Results go to out/bench/microgravity.json (README "Microgravity").

About 25 minutes on 2 cores (the adaptive runs take 2-3 minutes each)."""

import json
from pathlib import Path

import numpy as np
import pytest

from drake_eddy.experiment import run_experiment
from drake_eddy.scenario import load_scenario

MICROGRAVITY = "diagrams/microgravity.yaml"
OUT = Path("out/bench")
RESULTS = {}


def record(name, summary):
    """Keeps the numbers of one run for out/bench/microgravity.json and prints them."""
    keep = {key: summary[key] for key in ("tracking", "detumble", "estimate", "wall_time_s", "realtime_factor")
            if key in summary}
    RESULTS[name] = keep
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "microgravity.json").write_text(json.dumps(RESULTS, indent=2))
    tracking, line = summary["tracking"], f"\n{name}: {summary['wall_time_s']:.0f} s wall"
    line += (f", final {tracking['position_error_final_m'] * 1e3:.3f} mm / "
             f"{np.degrees(tracking['orientation_error_final_rad']):.3f} deg, mean "
             f"{tracking['position_error_mean_m'] * 1e3:.3f} mm / "
             f"{np.degrees(tracking['orientation_error_mean_rad']):.3f} deg")
    if "detumble" in summary:
        d = summary["detumble"]
        line += (f"; {np.degrees(d['initial_rate_rad_s']):.2f} -> {np.degrees(d['final_rate_rad_s']):.3f} deg/s, below "
                 f"0.5 deg/s from {d['time_to_rate_s']} s, held within {d['max_displacement_m'] * 1e3:.2f} mm")
    if "estimate" in summary:
        e = summary["estimate"]
        line += (f"; radius {e['radius_final_m'] * 1e3:.3f} mm ({e['radius_error_final'] * 100:+.2f}%), conductivity "
                 f"{e['conductivity_final']:.4g} S/m ({e['conductivity_error_final'] * 100:+.2f}%), radius within 2% "
                 f"from {e['time_to_2pct_s']} s, conductivity from {e['conductivity_time_to_2pct_s']} s")
    print(line)


def run(name, tmp_path, text=None, label=None):
    summary = run_experiment(load_scenario(MICROGRAVITY, name, text), tmp_path / (label or name), progress=False)
    record(label or name, summary)
    return summary


def test_hold(tmp_path):
    tracking = run("MicrogravityHold", tmp_path)["tracking"]
    assert tracking["position_error_final_m"] < 1e-3 and tracking["orientation_error_final_rad"] < np.radians(1.0)


def test_path(tmp_path):
    tracking = run("MicrogravityPath", tmp_path)["tracking"]
    assert tracking["position_error_max_m"] < 2e-3 and tracking["orientation_error_final_rad"] < np.radians(1.0)


def test_detumble(tmp_path):
    detumble = run("MicrogravityDetumble", tmp_path)["detumble"]
    assert detumble["final_rate_rad_s"] < np.radians(0.5) and detumble["max_displacement_m"] < 0.010


def test_raft_detumble(tmp_path):
    summary = run("RaftDetumble", tmp_path)
    assert summary["detumble"]["final_rate_rad_s"] < np.radians(0.5)
    assert summary["tracking"]["position_error_final_m"] < 2e-3  # back on the square


ADAPTIVE_CASES = {
    "MicrogravityAdaptive": None,
    "MicrogravityAdaptive, copper sphere from 30 mm and aluminium's conductivity":
        "object: {shape: copper_sphere}\ncontroller: {radius: 0.03, conductivity: 3.5e7}",
    "MicrogravityAdaptive, aluminium sphere of 25 mm from 15 mm":
        "object: {shape: aluminium_sphere, radius: 0.025}\ncontroller: {radius: 0.015, conductivity: 5.8e7}",
}


@pytest.mark.parametrize("label", list(ADAPTIVE_CASES))
def test_adaptive(label, tmp_path):
    estimate = run("MicrogravityAdaptive", tmp_path, ADAPTIVE_CASES[label], label=label)["estimate"]
    assert abs(estimate["radius_error_final"]) < 0.03 and abs(estimate["conductivity_error_final"]) < 0.05


def test_radius_step(tmp_path):
    estimate = run("MicrogravityRadiusStep", tmp_path)["estimate"]
    assert abs(estimate["radius_error_final"]) < 0.03 and abs(estimate["conductivity_error_final"]) < 0.05


def test_coil_layout_study():
    """The layouts' worst-case reach at the centre (control.workspace.layout_study): the tetrahedron
    (shipped) against the others, overall and per coil."""
    from drake_eddy.control.workspace import layout_study

    table = layout_study()
    RESULTS["layout_study_N"] = {name: {"worst": worst, "worst_sampled": sampled, "median": median}
                                 for name, (worst, sampled, median) in table.items()}
    (OUT / "microgravity.json").write_text(json.dumps(RESULTS, indent=2))
    print("\ncoil layouts, worst-case reach at the centre (N, balanced weights):")
    for name, (worst, sampled, median) in table.items():
        print(f"  {name:<30s} worst {worst:.3g} (sampled {sampled:.3g}), median {median:.3g}")
    coils = {name: int(name.split("(")[1].rstrip(")")) for name in table}
    tetra = table["tetrahedron (4)"][0]
    assert tetra >= 0.9 * max(worst for worst, _, _ in table.values())
    assert tetra / 4 == max(worst / coils[name] for name, (worst, _, _) in table.items())
