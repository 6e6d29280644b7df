"""Tests of the several-coil allocator (allocate_multi): coils at distinct frequencies whose
time-averaged wrenches add."""

import numpy as np
import pytest

from drake_eddy.control.allocation import (
    MET_TOLERANCE,
    PLANAR_WEIGHTS,
    MultiAllocation,
    allocate,
    allocate_multi,
    frequency_slots,
    relative_residual,
    scaled_to_authority,
)
from drake_eddy.physics.bodies import RAFT, solid_sphere
from drake_eddy.physics.wrench_model import continuous_wrench, induced_dipole_wrench, induced_dipole_wrench_multi

COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
R, SIGMA, M_MAX = 0.02, 5.8e7, 40.0
BAND = (8.5, 11.5)
PLANAR = PLANAR_WEIGHTS * np.array([1, 1, 100.0, 1, 1, 1])
WEIGHTS = {"full": np.ones(6), "planar": PLANAR}


def square_position(rng):
    return np.array([*rng.uniform(-0.05, 0.05, size=2), -0.03])


def requests(rng, count):
    """Positions on the square with requests from easy to beyond four coils' reach."""
    for k in range(count):
        size = [3e-6, 3e-5, 1e-4, 3e-4][k % 4]
        yield square_position(rng), rng.normal(size=6) * np.array([size / 10] * 3 + [size] * 3)


def check(result, p, w_des, weights, band=BAND, separation=1.0):
    """The invariants of every MultiAllocation."""
    commands = result.commands
    assert commands.shape == (len(COILS), 5) and np.all(np.isfinite(commands))
    active = commands[:, 0] > 0
    np.testing.assert_array_equal(commands[~active], 0)  # inactive rows are all zero
    assert np.all(commands[:, 0] <= M_MAX * (1 + 1e-12))
    np.testing.assert_allclose(np.linalg.norm(commands[active, 1:4], axis=1), 1.0, rtol=1e-12)
    freqs = commands[active, 4]
    assert np.all((freqs >= band[0]) & (freqs <= band[1]))
    if len(freqs) > 1:
        assert np.min(np.diff(np.sort(freqs))) >= separation - 1e-9
    # The prediction is the sum of the active coils' continuous-model wrenches, and the residual its error.
    total = sum((continuous_wrench(p - COILS[i], commands[i, 1:4], commands[i, 0], commands[i, 4], R, SIGMA)
                 for i in np.flatnonzero(active)), np.zeros(6))
    np.testing.assert_allclose(result.wrench, total, rtol=1e-9, atol=1e-12 * np.abs(total).max() + 1e-300)
    scale = np.sum(weights * w_des**2)
    assert result.residual == pytest.approx(np.sum(weights * (w_des - total) ** 2), rel=1e-9, abs=1e-16 * scale)
    np.testing.assert_array_equal(result.command(), commands.reshape(-1))


@pytest.mark.parametrize("weights", WEIGHTS, ids=list(WEIGHTS))
def test_invariants_and_never_worse_than_one_coil(weights):
    q = WEIGHTS[weights]
    rng = np.random.default_rng(0)
    for p, w_des in requests(rng, 24):
        result = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, q)
        check(result, p, w_des, q)
        band = allocate(p, w_des, COILS, R, SIGMA, 10.0, M_MAX, q, freq_bounds_hz=BAND)
        fixed = allocate(p, w_des, COILS, R, SIGMA, 10.0, M_MAX, q)
        exact = 1e-15 * np.sum(q * w_des**2)  # both met to the solvers' tolerance (relative residual 3e-8)
        assert result.residual <= band.residual * (1 + 1e-9) + exact
        assert result.residual <= fixed.residual * (1 + 1e-9) + exact


def test_recovers_a_wrench_made_by_three_coils():
    """A request that three coils at the band's slots make exactly (one coil cannot): met to 1e-6."""
    rng = np.random.default_rng(1)
    slots = [11.5, 10.5, 9.5]
    cases = 0
    while cases < 10:
        p = square_position(rng)
        coils = rng.permutation(4)[:3]
        w_des = sum(continuous_wrench(p - COILS[i], rng.normal(size=3), rng.uniform(30, 40), f, R, SIGMA)
                    for i, f in zip(coils, slots))
        scale = np.sum(PLANAR * w_des**2)
        if allocate(p, w_des, COILS, R, SIGMA, 10.0, M_MAX, PLANAR, freq_bounds_hz=BAND).residual < 1e-4 * scale:
            continue  # one coil can do this one
        cases += 1
        result = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR)
        check(result, p, w_des, PLANAR)
        assert np.sqrt(result.residual / scale) < 1e-6


def test_same_relative_accuracy_for_tiny_and_large_requests():
    p = np.array([0.03, -0.02, -0.03])
    shape = sum(continuous_wrench(p - COILS[i], a, 30.0, f, R, SIGMA)
                for i, a, f in ((0, [0.3, 0.2, 0.9], 11.5), (2, [-0.5, 0.1, 0.4], 10.5)))
    shape /= np.linalg.norm(shape[3:])
    m_max = 3000.0
    for exponent in range(-14, -2):
        w_des = shape * 10.0**exponent
        result = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, m_max, PLANAR)
        assert np.sqrt(result.residual / np.sum(PLANAR * w_des**2)) < 1e-6, exponent


def test_zero_request_and_outside_the_workspace_switch_everything_off():
    p = np.array([0.01, 0.02, -0.03])
    for w_des in (np.zeros(6), np.array([1e-6, 0, 0, 0, 0, 1e-5])):  # nothing, or only unweighted rows
        off = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR)
        np.testing.assert_array_equal(off.commands, 0)
        assert off.in_workspace and off.dipole_strength == 0 and np.all(off.wrench == 0)
    far = allocate_multi([3.0, 0, -0.03], np.array([0, 0, 0, 1e-5, 0, 0]), COILS, R, SIGMA, BAND, M_MAX, PLANAR)
    np.testing.assert_array_equal(far.commands, 0)
    assert not far.in_workspace


def test_a_narrow_band_limits_the_active_coils():
    """Only floor(width / separation) + 1 coils fit in the band."""
    rng = np.random.default_rng(2)
    for band, separation, most in (((9.5, 10.7), 1.0, 2), ((10.0, 10.9), 1.0, 1), ((8.5, 11.5), 1.5, 3),
                                   ((8.5, 11.5), 0.5, 4)):
        for _ in range(4):
            p = square_position(rng)
            w_des = np.array([0, 0, 0, *rng.normal(size=2) * 1e-3, 0])  # beyond one coil's reach
            result = allocate_multi(p, w_des, COILS, R, SIGMA, band, M_MAX, PLANAR, min_separation_hz=separation)
            check(result, p, w_des, PLANAR, band, separation)
            assert 1 <= len(result.active) <= most
            if most > 1:
                assert len(result.active) > 1  # a request beyond one coil uses more


def test_frequency_slots_follow_the_capacity():
    increasing = lambda f: f  # noqa: E731
    np.testing.assert_allclose(frequency_slots((8.5, 11.5), 4, 1.0, increasing), [11.5, 10.5, 9.5, 8.5])
    np.testing.assert_allclose(frequency_slots((5.0, 15.0), 3, 1.0, increasing), [15.0, 14.0, 13.0])
    peaked = lambda f: -(f - 10.2) ** 2  # noqa: E731
    slots = frequency_slots((5.0, 15.0), 3, 1.0, peaked)
    np.testing.assert_allclose(np.sort(slots), [9.2, 10.2, 11.2], atol=0.1)
    assert abs(slots[0] - 10.2) < 0.1  # highest capacity first
    with pytest.raises(ValueError, match="freq_bounds_hz"):
        frequency_slots((8.5, 9.0), 2, 1.0, increasing)


def test_reaches_more_force_than_one_coil():
    """The largest pure planar force met within 1% (bisection on the magnitude, as in the benchmark) at a
    few positions and directions: never less than one coil's at 10 Hz, 1.3 times more on average."""
    def largest(solve, p, u, lo=1e-7, hi=1e-2):
        def met(force):
            w_des = np.array([0, 0, 0, force * u[0], force * u[1], 0])
            return np.sqrt(solve(p, w_des).residual) <= 0.01 * force
        assert met(lo) and not met(hi)
        for _ in range(14):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if met(mid) else (lo, mid)
        return lo

    ratios = []
    for p in ([0.0, 0.0, -0.03], [0.05, -0.03, -0.03]):
        for angle in (0.3, 1.9, 3.6, 5.1):
            u = np.array([np.cos(angle), np.sin(angle)])
            one = largest(lambda p, w: allocate(p, w, COILS, R, SIGMA, 10.0, M_MAX, PLANAR), np.array(p), u)
            multi = largest(lambda p, w: allocate_multi(p, w, COILS, R, SIGMA, BAND, M_MAX, PLANAR), np.array(p), u)
            ratios.append(multi / one)
    assert min(ratios) >= 1.0 and np.mean(ratios) >= 1.3


def test_the_truth_model_adds_distinct_frequencies_separately():
    """What the prediction relies on: in the truth model, sources at different frequencies add their
    wrenches (each alone computed separately), while at one frequency they interfere."""
    rng = np.random.default_rng(4)
    p = square_position(rng)
    w_des = np.array([0, 0, 0, 2e-4, -1e-4, 0])
    result = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR)
    on = result.active
    assert len(on) >= 2
    cmd = result.commands[on]
    together = induced_dipole_wrench_multi(p - COILS[on], cmd[:, 1:4], cmd[:, 0], cmd[:, 4], R, SIGMA)
    alone = sum(induced_dipole_wrench(p - COILS[i], c[1:4], c[0], c[4], R, SIGMA) for i, c in zip(on, cmd))
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-20)
    same = induced_dipole_wrench_multi(p - COILS[on], cmd[:, 1:4], cmd[:, 0], np.full(len(on), 10.0), R, SIGMA)
    alone_same = sum(induced_dipole_wrench(p - COILS[i], c[1:4], c[0], 10.0, R, SIGMA) for i, c in zip(on, cmd))
    assert np.linalg.norm(same - alone_same) > 1e-3 * np.linalg.norm(alone_same)


def test_command_layout_and_bad_input():
    commands = np.zeros((4, 5))
    commands[1] = [20.0, 0, 0, 1, 11.5]
    commands[3] = [35.0, 1, 0, 0, 9.5]
    result = MultiAllocation(commands=commands, wrench=np.zeros(6), residual=0.0, iterations=0)
    np.testing.assert_array_equal(result.command(4), commands.reshape(-1))
    assert result.coil == 3 and result.dipole_strength == 35.0 and list(result.active) == [1, 3]
    with pytest.raises(ValueError, match="freq_hz"):
        result.command(4, 10.0)
    with pytest.raises(ValueError, match="num_coils"):
        result.command(3)
    args = ([0, 0, -0.03], np.ones(6) * 1e-5, COILS, R, SIGMA, BAND, M_MAX, np.ones(6))
    for bad in ((11.5, 8.5), (-1.0, 2.0), (1.0, np.inf)):
        with pytest.raises(ValueError, match="freq_bounds_hz"):
            allocate_multi(*args[:5], bad, *args[6:])
    with pytest.raises(ValueError, match="min_separation_hz"):
        allocate_multi(*args, min_separation_hz=0.0)
    with pytest.raises(ValueError, match="m_max"):
        allocate_multi(*args[:6], -1.0, args[7])


def test_the_beat_averages_out_and_the_raft_barely_feels_it():
    """Time domain, truth model (induced point dipole): four coils at 8.5, 9.5, 10.5 and 11.5 Hz. Each
    source's field induces the sphere's moment at its own frequency; the instantaneous force
    F_i(t) = m_s,j(t) dB_j/dx_i(t) has cross terms between coils that oscillate at the differences (1 Hz
    and more) and the sums of the frequencies. Over the common period (2 s) the mean force is the sum of
    the coils' time-averaged forces (what the allocator predicts, in the truth model). The oscillating
    rest is not small as a force (here about twice the mean), but at 1 Hz and above it moves a free
    raft (the foam raft with the copper sphere, 0.32 kg; no drag, which only damps it further) by
    x(t) = -F_w / (m w^2) per frequency: micrometres in the plane (the slowest beat, 1 Hz, averages out
    within 1 s), under a tenth of the 0.25 mm tracking target."""
    from drake_eddy.physics.dipole import MU0, dipole_field, dipole_field_gradient, rotating_dipole_phasor
    from drake_eddy.physics.wrench_model import polarizability

    p = np.array([0.02, -0.01, -0.03])
    result = allocate_multi(p, np.array([0, 0, 0, 3e-4, 1e-4, 0]), COILS, R, SIGMA, BAND, M_MAX, PLANAR)
    on = result.active
    assert len(on) == 4
    cmd = result.commands[on]
    t = np.arange(2000) * (2.0 / 2000)  # the common period of 8.5 ... 11.5 Hz is 2 s; 1 kHz sampling
    field, gradient, moment = 0.0, 0.0, 0.0
    for i, row in zip(on, cmd):
        phasor = rotating_dipole_phasor(row[0], row[1:4])
        b = dipole_field(p - COILS[i], phasor)  # (3,) complex, e^{-i w t}
        g = dipole_field_gradient(p - COILS[i], phasor)  # (3, 3)
        alpha = 4 * np.pi * R**3 / MU0 * polarizability(row[4], R, SIGMA)
        rotation = np.exp(-2j * np.pi * row[4] * t)[:, None]
        field = field + np.real(b * rotation)
        gradient = gradient + np.real(g[None] * rotation[:, :, None])
        moment = moment + np.real(alpha * b * rotation)
    force = np.einsum("tj,tij->ti", moment, gradient)  # (T, 3)
    mean = force.mean(axis=0)
    averaged = sum(induced_dipole_wrench(p - COILS[i], row[1:4], row[0], row[4], R, SIGMA)[3:]
                   for i, row in zip(on, cmd))
    np.testing.assert_allclose(mean, averaged, rtol=1e-9, atol=1e-12 * np.abs(averaged).max())
    assert np.abs(force - mean).max() > 0.1 * np.linalg.norm(mean)  # the beat is not small as a force
    spectrum = np.fft.rfft(force - mean, axis=0)
    omega = 2 * np.pi * np.fft.rfftfreq(len(t), t[1] - t[0])
    assert np.all(np.abs(spectrum[omega < 2 * np.pi * 0.99]) < 1e-9 * np.abs(spectrum).max())  # nothing below 1 Hz
    raft_mass = RAFT.properties().mass + solid_sphere(R, 8960.0).mass  # the foam raft with the copper sphere
    response = np.where(omega > 0, -1.0 / (raft_mass * np.maximum(omega, 1e-9) ** 2), 0.0)[:, None]
    displacement = np.fft.irfft(spectrum * response, n=len(t), axis=0)
    planar = np.linalg.norm(displacement[:, :2], axis=1).max()
    print(f"beat force up to {np.abs(force - mean).max():.3g} N around a mean of {np.linalg.norm(mean):.3g} N; "
          f"raft displacement in the plane up to {planar * 1e6:.3g} um")
    assert planar < 25e-6  # a tenth of the tracking target at most


def test_a_canonical_model_passed_in_is_used_as_the_default_one():
    from drake_eddy.physics.wrench_model import canonical_values

    rng = np.random.default_rng(6)
    for p, w_des in requests(rng, 4):
        a = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR)
        b = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR, canonical=canonical_values)
        np.testing.assert_allclose(a.commands, b.commands, rtol=1e-9, atol=1e-12)


def test_one_coil_while_it_meets_the_request_then_several_scaled_to_their_authority():
    """With single_tolerance = MET_TOLERANCE (the Allocator's choice): a request one coil meets within
    it is answered by one coil (the one-coil allocation's own answer); beyond one coil several come on.
    Then "met" grows monotonically with the request's size, so scaled_to_authority over allocate_multi
    finds the largest fraction met, against a scan of fractions (each solved alone), and that fraction
    is at least the one-coil allocation's."""
    p = np.array([0.02, -0.01, -0.03])
    w_big = np.array([0, 0, 2e-7, 3e-4, 1e-4, 0])  # beyond one coil, within four
    one_alpha = scaled_to_authority(lambda w: allocate(p, w, COILS, R, SIGMA, BAND[1], M_MAX, PLANAR,
                                                         freq_bounds_hz=BAND), w_big, PLANAR)[1]

    def multi(w):
        return allocate_multi(p, w, COILS, R, SIGMA, BAND, M_MAX, PLANAR, single_tolerance=MET_TOLERANCE)
    small = 0.5 * one_alpha * w_big
    answer = multi(small)
    assert len(answer.active) == 1 and relative_residual(answer, small, PLANAR) <= MET_TOLERANCE
    fractions = np.linspace(0.01, 1.0, 100)
    met = np.array([relative_residual(multi(a * w_big), a * w_big, PLANAR) <= MET_TOLERANCE for a in fractions])
    largest = fractions[met].max()
    assert np.all(met[fractions <= largest])  # monotone: every smaller fraction is met too
    result, alpha = scaled_to_authority(multi, w_big, PLANAR)
    assert largest - 1.0 / 64 - 0.01 <= alpha <= largest + 0.01
    assert alpha > 1.3 * one_alpha and len(result.active) >= 2
    check(result, p, alpha * w_big, PLANAR)


def test_a_falling_strength_bound_bounds_every_coil_at_its_frequency():
    """The voltage limit's bound (a V / sqrt(R^2 + (2 pi f L)^2): 34 A m^2 at 10 Hz, 31 at 11.5 Hz): no
    active coil asks more than the bound at its own frequency, the prediction is still the sum of the
    coils' wrenches, and the answer is never worse than the one-coil allocation under the same bound."""
    def bound(freqs):
        return 4.94 * 24.0 / np.sqrt(1.5**2 + (2 * np.pi * np.asarray(freqs, dtype=float) * 0.05) ** 2)
    rng = np.random.default_rng(61)
    several = 0
    for p, w_des in requests(rng, 24):
        result = allocate_multi(p, w_des, COILS, R, SIGMA, BAND, M_MAX, PLANAR, m_max_at=bound)
        check(result, p, w_des, PLANAR)
        on = result.active
        assert np.all(result.commands[on, 0] <= bound(result.commands[on, 4]) * (1 + 1e-12))
        one = allocate(p, w_des, COILS, R, SIGMA, BAND[1], M_MAX, PLANAR, freq_bounds_hz=BAND, m_max_at=bound)
        met = (1e-6 * np.linalg.norm(np.sqrt(PLANAR) * w_des)) ** 2  # both met to the Newton tolerance
        assert result.residual <= one.residual * (1 + 1e-9) + met
        several += len(on) > 1
    assert several >= 6
