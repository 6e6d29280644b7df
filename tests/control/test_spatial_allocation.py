"""The allocator with all six wrench rows weighted and coils around the object (not in one plane), as
the 6-DOF stack uses it: wrenches made by known commands are met, checked with the continuous model
evaluated independently (wrench_model.continuous_wrench)."""

import numpy as np
import pytest

from drake_eddy.control.allocation import allocate, allocate_multi
from drake_eddy.physics.wrench_model import continuous_wrench

TETRA = 0.15 / np.sqrt(3) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1.0]])
R, SIGMA, M_MAX = 0.02, 5.8e7, 40.0
WEIGHTS = np.array([225.0] * 3 + [1.0] * 3)


def commanded_wrench(p_W, commands, coils):
    """The continuous model's total wrench [tau; f] of command rows [M, axis, f] (N, 5), coils summed."""
    total = np.zeros(6)
    for row, coil in zip(np.asarray(commands).reshape(-1, 5), coils):
        if row[0] > 0:
            total += continuous_wrench(p_W - coil, row[1:4], row[0], row[4], R, SIGMA)
    return total


@pytest.mark.parametrize("seed", range(4))
def test_one_coil_wrench_in_six_rows_is_recovered(seed):
    rng = np.random.default_rng(seed)
    p_W = 0.01 * rng.normal(size=3)
    coil = int(rng.integers(4))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    target = continuous_wrench(p_W - TETRA[coil], axis, 30.0, 10.0, R, SIGMA)
    result = allocate(p_W, target, TETRA, R, SIGMA, 10.0, M_MAX, WEIGHTS)
    achieved = commanded_wrench(p_W, result.command(4), TETRA)
    np.testing.assert_allclose(achieved, target, rtol=0, atol=1e-7 * np.abs(target).max())
    assert result.residual <= 1e-12 * np.sum(WEIGHTS * target**2)
    assert abs(target[0]) > 1e-3 * np.abs(target[:3]).max()  # the torque rows x and y are in play


@pytest.mark.parametrize("seed", range(4))
def test_a_six_dof_wrench_is_met_exactly_by_several_coils(seed):
    """A wrench no single coil makes (random in all six rows): the multi-coil allocation meets it to 1e-6
    relative, with the coils' frequencies within the band, 1 Hz apart, and no M above m_max."""
    rng = np.random.default_rng(10 + seed)
    p_W = 0.01 * rng.normal(size=3)
    direction = rng.normal(size=6)
    target = 2e-4 * direction / np.linalg.norm(np.sqrt(WEIGHTS) * direction)
    single = allocate(p_W, target, TETRA, R, SIGMA, 10.0, M_MAX, WEIGHTS)
    assert single.residual > 1e-3 * np.sum(WEIGHTS * target**2)  # one coil cannot
    result = allocate_multi(p_W, target, TETRA, R, SIGMA, (8.5, 11.5), M_MAX, WEIGHTS)
    achieved = commanded_wrench(p_W, result.commands, TETRA)
    np.testing.assert_allclose(np.sqrt(WEIGHTS) * achieved, np.sqrt(WEIGHTS) * target, rtol=0,
                               atol=1e-6 * np.linalg.norm(np.sqrt(WEIGHTS) * target))
    on = result.commands[result.commands[:, 0] > 0]
    assert len(on) >= 2 and np.all(on[:, 0] <= M_MAX * (1 + 1e-12))
    freqs = np.sort(on[:, 4])
    assert np.all((freqs >= 8.5 - 1e-9) & (freqs <= 11.5 + 1e-9)) and np.all(np.diff(freqs) >= 1.0 - 1e-9)
