"""The physics demo (`drake-eddy physics`, the interim `make run`) writes what it promises."""

import json

import numpy as np
import pytest

from drake_eddy import cli, physics_report


def test_cli_writes_table_and_figures(tmp_path, capsys):
    assert cli.main(["physics", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "3.4745e-05" in printed and "1.1364e-05" in printed  # physics.md section 5, as printed
    values = json.loads((tmp_path / "canonical_values.json").read_text())["values"]
    assert values["f_phi_90"] == pytest.approx(5.1137e-5, rel=1e-4)
    assert values["f_theta_max_45deg"] == pytest.approx(8.686e-6, rel=1e-3)
    for name in ("canonical_vs_frequency.png", "continuous_vs_truth.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_components_over_theta_differ_only_in_f_theta():
    theta = np.linspace(0, np.pi, 37)
    truth = physics_report.components_over_theta(theta)
    model = physics_report.components_over_theta(theta, model=physics_report.continuous_wrench)
    for name in truth:
        gap = np.max(np.abs(truth[name] - model[name]))
        if name == "f_theta":
            assert gap == pytest.approx(8.686e-6, rel=1e-3)
        else:
            assert gap < 1e-9 * np.max(np.abs(truth["f_rho"]))
