"""Tests of the eddy-current wrench models against physics.md and against independent methods."""

import numpy as np
import pytest

from drake_eddy.physics.bodies import solid_cylinder, solid_sphere
from drake_eddy.physics.dipole import MU0, rotating_dipole, rotating_dipole_phasor
from drake_eddy.physics.wrench_model import (
    canonical_position_wrench,
    canonical_values,
    continuous_wrench,
    dimensionless_frequency,
    induced_dipole_wrench,
    induced_dipole_wrench_multi,
    induced_dipole_wrench_unchecked,
    induced_wrench,
    instantaneous_induced_dipole_wrench,
    polarizability,
    polarizability_of_x,
    sphere_moment_function,
    spherical_frame,
)

# physics.md section 5, canonical case (the paper's FEA set-up).
CANONICAL = dict(dipole_strength=200.0, freq_hz=10.0, radius=0.05, conductivity=5.8e7)
RHO = 0.5
COPPER_RIG = dict(dipole_strength=40.0, freq_hz=10.0, radius=0.02, conductivity=5.8e7)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def pose_at_theta(axis, theta, rho, azimuth_vector):
    """p at polar angle theta from ``axis`` (unit), in the plane spanned by axis and azimuth_vector."""
    e = azimuth_vector - axis * (azimuth_vector @ axis)
    e /= np.linalg.norm(e)
    return rho * (np.cos(theta) * axis + np.sin(theta) * e)


def mode_sum_polarizability(x, n_modes=200000):
    """beta(X) = sum_n 3/(n pi)^2 i y_n/(1 - i y_n), y_n = X/(n pi)^2 (physics.md section 2), with the
    tail beyond n_modes summed in its small-y form 3 i X/(n pi)^4."""
    n = np.arange(1, n_modes + 1, dtype=float)
    k2 = (n * np.pi) ** 2
    y = x / k2
    head = np.sum(3.0 / k2 * 1j * y / (1.0 - 1j * y))
    tail = 3j * x / np.pi**4 / (3.0 * n_modes**3)  # sum_{n>N} n^-4 ~ 1/(3 N^3)
    return head + tail


class TestPolarizability:
    def test_canonical_case(self):
        x = dimensionless_frequency(**{k: CANONICAL[k] for k in ("freq_hz", "radius", "conductivity")})
        assert x == pytest.approx(11.449, abs=5e-4)
        beta = polarizability(10.0, 0.05, 5.8e7)
        assert beta.real == pytest.approx(-0.180963, abs=1e-6)
        assert beta.imag == pytest.approx(0.177560, abs=1e-6)

    @pytest.mark.parametrize("x", [1e-3, 0.0099, 0.0101, 0.1, 1.0, 11.449, 100.0, 1e3])
    def test_matches_mode_sum(self, x):
        assert polarizability_of_x(x) == pytest.approx(mode_sum_polarizability(x), rel=1e-6)

    def test_low_frequency_limit(self):
        for x in (1e-4, 1e-3, 1e-2, 0.02):
            expected = 1j * x / 30 - x**2 / 315
            beta = polarizability_of_x(x)
            assert beta.imag == pytest.approx(expected.imag, rel=x)  # next term is O(X^3)
            assert beta.real == pytest.approx(expected.real, rel=x)

    def test_high_frequency_limit(self):
        beta = polarizability_of_x(np.array([1e4, 1e6, 1e8]))
        assert np.all(np.isfinite(beta))
        # beta -> -1/2 + (3/2)/(kr) as X grows: the error falls like X^-1/2.
        assert np.abs(beta + 0.5) == pytest.approx(1.5 / np.sqrt([1e4, 1e6, 1e8]), rel=0.02)

    def test_signs_and_peak(self):
        x = np.linspace(0.05, 60, 20000)
        beta = polarizability_of_x(x)
        assert np.all(beta.real < 0) and np.all(beta.imag > 0)
        assert x[np.argmax(beta.imag)] == pytest.approx(11.6, abs=0.1)

    def test_zero_conductivity_gives_zero(self):
        assert polarizability(10.0, 0.02, 0.0) == 0

    def test_continuous_across_series_switch(self):
        below, above = polarizability_of_x(np.array([0.01 - 1e-9, 0.01 + 1e-9]))
        slope = 1j / 30 - 2 * 0.01 / 315  # d beta / dX near X = 0.01
        assert abs(above - below - 2e-9 * slope) < 1e-9 * abs(above)

    @pytest.mark.parametrize("name, args", [
        ("freq_hz", (-1.0, 0.02, 5.8e7)), ("radius", (10.0, -0.02, 5.8e7)),
        ("conductivity", (10.0, 0.02, -1.0)), ("radius", (10.0, np.nan, 5.8e7))])
    def test_bad_input(self, name, args):
        with pytest.raises(ValueError, match=name):
            polarizability(*args)


class TestCanonicalValues:
    def test_canonical_case_table(self):
        c = canonical_values(RHO, **CANONICAL)
        # physics.md section 5, to 4 significant digits.
        for value, expected in zip(c, (3.4745e-5, 8.6862e-5, 5.1137e-5, 5.6819e-6, 1.1364e-5)):
            assert float(value) == pytest.approx(expected, rel=1e-4)

    def test_rig_like_case(self):
        c = canonical_values(0.15, **COPPER_RIG)
        assert dimensionless_frequency(10.0, 0.02, 5.8e7) == pytest.approx(1.83, abs=0.005)
        assert c.f_rho_0 == pytest.approx(2.32e-5, rel=5e-3)  # given to 3 significant digits
        assert c.f_phi_90 == pytest.approx(1.99e-4, rel=5e-3)  # given to 3 significant digits
        assert c.tau_rho_0 == pytest.approx(6.65e-6, rel=5e-3)  # given to 3 significant digits

    def test_far_field_ratios(self):
        c = canonical_values(np.array([0.1, 0.3, 1.0]), **COPPER_RIG)
        np.testing.assert_allclose(c.f_rho_90 / c.f_rho_0, 2.5)
        np.testing.assert_allclose(c.tau_theta_90 / c.tau_rho_0, 2.0)

    def test_low_frequency_limits(self):
        """physics.md section 5 closed forms for X << 1 (f in Hz)."""
        m, r, rho, sigma = 40.0, 0.02, 0.15, 5.8e7
        for f, rel_torque, rel_force in ((0.01, 1e-4, 1e-4), (1.0 / 1.83, 0.01, 0.01), (2.0 / 1.83, 0.04, 0.04)):
            c = canonical_values(rho, m, f, r, sigma)
            tau_rho_0 = f * sigma * MU0**2 * m**2 * r**5 / (60 * rho**6)
            f_phi_90 = 3 * f * sigma * MU0**2 * m**2 * r**5 / (40 * rho**7)
            f_rho_0 = 2 * np.pi / 210 * f**2 * sigma**2 * MU0**3 * m**2 * r**7 / rho**7
            assert c.tau_rho_0 == pytest.approx(tau_rho_0, rel=rel_torque)
            assert c.f_phi_90 == pytest.approx(f_phi_90, rel=rel_torque)
            assert c.f_rho_0 == pytest.approx(f_rho_0, rel=rel_force)

    def test_truth_model_at_canonical_positions(self):
        """The phasor truth model (a second method) reproduces the closed-form canonical values."""
        c = canonical_values(RHO, **CANONICAL)
        w = np.array([0.0, 0.0, 1.0])
        on_axis = induced_dipole_wrench(RHO * w, w, **CANONICAL)
        np.testing.assert_allclose(on_axis, [0, 0, c.tau_rho_0, 0, 0, c.f_rho_0], atol=1e-12)
        side = induced_dipole_wrench([RHO, 0, 0], w, **CANONICAL)  # i_rho = x, i_phi = y, i_theta = -z
        np.testing.assert_allclose(side, [0, 0, -c.tau_theta_90, c.f_rho_90, c.f_phi_90, 0], atol=1e-12)


class TestTruthAgainstTimeDomain:
    """The phasor model against the decay modes integrated in time (tests/physics/conftest.py)."""

    @staticmethod
    def brute(time_domain, p, axes, m, f, period, steps_per_period=2000, periods=3, spin=None):
        t, wrench = time_domain.wrench(p, axes, m, f, time_domain.sphere_modes(0.02, 5.8e7), periods * period,
                                       period / steps_per_period, spin=spin)
        return time_domain.average_over_last(t, wrench, period)

    @pytest.mark.parametrize("axis", [[0, 0, 1.0], [0.3, -0.5, 0.8]])
    def test_single_source(self, axis, time_domain):
        p = np.array([0.11, -0.04, 0.13])
        expected = induced_dipole_wrench(p, axis, **COPPER_RIG)
        brute = self.brute(time_domain, [p], [np.asarray(axis)], [40.0], [10.0], period=0.1)
        np.testing.assert_allclose(brute, expected, rtol=2e-3, atol=2e-3 * np.abs(expected).max())

    def test_two_sources_same_frequency_interfere(self, time_domain):
        p = np.array([[0.1, 0.1, 0.15], [-0.1, 0.1, 0.15]])
        axes = np.array([[0, 1.0, 0], [0.5, 0, 1.0]])
        m, f = np.array([40.0, 30.0]), np.array([10.0, 10.0])
        expected = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7)
        brute = self.brute(time_domain, p, axes, m, f, period=0.1)
        np.testing.assert_allclose(brute, expected, rtol=2e-3, atol=2e-3 * np.abs(expected).max())
        separate = sum(induced_dipole_wrench(p[k], axes[k], m[k], f[k], 0.02, 5.8e7) for k in range(2))
        assert np.max(np.abs(expected - separate)) > 0.05 * np.abs(expected).max()  # interference is real

    def test_two_sources_different_frequencies_add(self, time_domain):
        p = np.array([[0.1, 0.1, 0.15], [-0.1, 0.1, 0.15]])
        axes = np.array([[0, 1.0, 0], [0.5, 0, 1.0]])
        m, f = np.array([40.0, 30.0]), np.array([10.0, 15.0])
        expected = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7)
        separate = sum(induced_dipole_wrench(p[k], axes[k], m[k], f[k], 0.02, 5.8e7) for k in range(2))
        np.testing.assert_allclose(expected, separate, rtol=1e-12)
        brute = self.brute(time_domain, p, axes, m, f, period=0.2, steps_per_period=4000, periods=2)
        np.testing.assert_allclose(brute, expected, rtol=3e-3, atol=3e-3 * np.abs(expected).max())


class TestCompiledTruthWrench:
    """One object's truth wrench goes through the compiled kernel (physics/_kernels.py); a batch through
    the numpy composition ``induced_wrench`` with ``sphere_moment_function``. The two are one model."""

    def test_kernel_equals_the_numpy_composition(self):
        rng = np.random.default_rng(7)
        for trial in range(600):
            count = int(rng.integers(1, 5))
            p = rng.normal(size=(count, 3)) * 0.2
            axes = rng.normal(size=(count, 3))
            m = rng.uniform(0.0, 40.0, count)
            # static, repeated (interfering), low-X (series) and arbitrary frequencies
            f = rng.choice([0.0, 10.0, 12.0, 1e-3, rng.uniform(0.0, 30.0)], count)
            phases = rng.uniform(-np.pi, np.pi, count) if trial % 2 else np.zeros(count)
            spin = [None, np.zeros(3), rng.normal(size=3) * rng.choice([1e-3, 1.0, 100.0])][trial % 3]
            radius, sigma = rng.uniform(0.005, 0.05), rng.uniform(0.0, 6e7)
            compiled = induced_dipole_wrench_unchecked(p, axes, m, f, radius, sigma, phases, angular_velocity=spin)
            composed = induced_wrench(p, axes, m, f, phases, sphere_moment_function(radius, sigma, spin))
            # the closed form of beta loses digits to cancellation just above the series range (X ~ 0.01)
            np.testing.assert_allclose(compiled, composed, rtol=0, atol=1e-9 * np.abs(composed).max())

    def test_a_batch_matches_its_objects_one_by_one(self):
        rng = np.random.default_rng(8)
        p, axes = rng.normal(size=(5, 2, 3)) * 0.2, rng.normal(size=(5, 2, 3))
        m, f = rng.uniform(1.0, 40.0, (5, 2)), np.array([10.0, 12.0])
        spin = rng.normal(size=(5, 3))
        batch = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7, angular_velocity=spin)
        one_by_one = [induced_dipole_wrench_multi(p[k], axes[k], m[k], f, 0.02, 5.8e7, angular_velocity=spin[k])
                      for k in range(5)]
        np.testing.assert_allclose(batch, one_by_one, rtol=1e-11, atol=0)


class TestContinuousModel:
    THETAS_DEG = [0, 45, 90, 135, 180]

    @pytest.mark.parametrize("seed", [0, 1, 2])
    @pytest.mark.parametrize("theta_deg", THETAS_DEG)
    def test_equals_truth_except_f_theta(self, seed, theta_deg):
        rng = np.random.default_rng(seed)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)  # a tilted axis
        theta = np.radians(theta_deg)
        p = pose_at_theta(axis, theta, 0.2, rng.normal(size=3))
        truth = induced_dipole_wrench(p, axis, **COPPER_RIG)
        model = continuous_wrench(p, axis, **COPPER_RIG)
        _, _, i_rho, i_theta, i_phi = spherical_frame(p, axis)
        scale = np.abs(truth).max()
        np.testing.assert_allclose(model[:3], truth[:3], atol=1e-9 * scale)  # torque: all components
        for direction in (i_rho, i_phi):
            assert model[3:] @ direction == pytest.approx(truth[3:] @ direction, abs=1e-9 * scale)
        c = canonical_values(0.2, **COPPER_RIG)
        f_theta = -(c.f_rho_90 - c.f_rho_0) / 6 * np.sin(2 * theta)  # physics.md section 3
        if 0 < theta_deg < 180:
            assert truth[3:] @ i_theta == pytest.approx(f_theta, abs=1e-9 * scale)
            assert model[3:] @ i_theta == pytest.approx(0.0, abs=1e-12 * scale)
        corrected = continuous_wrench(p, axis, **COPPER_RIG, f_theta_correction=True)
        np.testing.assert_allclose(corrected, truth, atol=1e-9 * scale)

    @pytest.mark.parametrize("theta_deg", [0, 10, 45, 90, 120, 180])
    def test_polynomial_form_equals_the_published_angular_form(self, theta_deg):
        """Eqs. 2-7 written out in the spherical frame, against the code's polynomial form."""
        rng = np.random.default_rng(theta_deg)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = np.radians(theta_deg)
        p = pose_at_theta(axis, theta, 0.25, rng.normal(size=3))
        c = canonical_values(0.25, **COPPER_RIG)
        _, _, i_rho, i_theta, i_phi = spherical_frame(p, axis)
        f_rho = (c.f_rho_0 - c.f_rho_90) / 2 * np.cos(2 * theta) + (c.f_rho_0 + c.f_rho_90) / 2
        force = f_rho * i_rho + c.f_phi_90 * np.sin(theta) * i_phi
        torque = c.tau_rho_0 * np.cos(theta) * i_rho + c.tau_theta_90 * np.sin(theta) * i_theta
        np.testing.assert_allclose(continuous_wrench(p, axis, **COPPER_RIG), np.concatenate([torque, force]),
                                   rtol=1e-10, atol=1e-10 * abs(c.f_phi_90))

    def test_f_theta_is_a_quarter_of_f_rho_0_at_45_degrees(self):
        c = canonical_values(RHO, **CANONICAL)
        w = np.array([0, 0, 1.0])
        p = pose_at_theta(w, np.pi / 4, RHO, np.array([1.0, 0, 0]))
        gap = induced_dipole_wrench(p, w, **CANONICAL)[3:] - continuous_wrench(p, w, **CANONICAL)[3:]
        assert np.linalg.norm(gap) == pytest.approx(8.686e-6, rel=1e-3)
        assert np.linalg.norm(gap) == pytest.approx(0.25 * c.f_rho_0, rel=1e-3)

    def test_on_axis_special_case(self):
        w = np.array([0.0, 0.6, 0.8])
        c = canonical_values(0.3, **COPPER_RIG)
        for sign in (1.0, -1.0):
            wrench = continuous_wrench(sign * 0.3 * w, w, **COPPER_RIG)
            assert np.all(np.isfinite(wrench))
            np.testing.assert_allclose(wrench[3:], c.f_rho_0 * sign * w, rtol=1e-12)
            np.testing.assert_allclose(wrench[:3], c.tau_rho_0 * w, rtol=1e-12)  # cos(theta) i_rho = w

    def test_pluggable_canonical_model(self):
        calls = []

        def doubled(rho, m, f, r, sigma):
            calls.append(rho)
            return canonical_values(rho, m, f, r, sigma)._replace(
                f_phi_90=2 * canonical_values(rho, m, f, r, sigma).f_phi_90)

        p, w = np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
        base = continuous_wrench(p, w, **COPPER_RIG)
        custom = continuous_wrench(p, w, **COPPER_RIG, canonical=doubled)
        assert calls
        assert custom[4] == pytest.approx(2 * base[4])
        np.testing.assert_allclose(np.delete(custom, 4), np.delete(base, 4))


class TestCanonicalPositionModel:
    def test_matches_continuous_at_canonical_poses(self):
        w = np.array([0.0, 0.0, 1.0])
        for p in ([0, 0, 0.2], [0, 0, -0.2], [0.2, 0, 0], [0.1, 0.1, 0]):
            np.testing.assert_allclose(canonical_position_wrench(p, w, **COPPER_RIG),
                                       continuous_wrench(p, w, **COPPER_RIG))

    def test_rejects_non_canonical_pose(self):
        with pytest.raises(ValueError, match="canonical"):
            canonical_position_wrench([0.1, 0, 0.1], [0, 0, 1.0], **COPPER_RIG)
        with pytest.raises(ValueError, match="canonical"):  # one bad pose in a batch is enough
            canonical_position_wrench([[0, 0, 0.2], [0.1, 0, 0.1]], [0, 0, 1.0], **COPPER_RIG)


MODELS = [induced_dipole_wrench, continuous_wrench]


class TestSymmetries:
    @pytest.mark.parametrize("model", MODELS)
    def test_scales_with_m_squared(self, model):
        p, w = np.array([0.1, -0.07, 0.15]), np.array([0.2, 0.9, -0.3])
        args = dict(COPPER_RIG)
        base = model(p, w, **args)
        args["dipole_strength"] = 3.7 * COPPER_RIG["dipole_strength"]
        np.testing.assert_allclose(model(p, w, **args), 3.7**2 * base, rtol=1e-12)

    @pytest.mark.parametrize("model", MODELS)
    def test_rotating_the_configuration_rotates_the_wrench(self, model):
        rng = np.random.default_rng(7)
        p, w = np.array([0.1, -0.07, 0.15]), np.array([0.2, 0.9, -0.3])
        base = model(p, w, **COPPER_RIG)
        for _ in range(5):
            R = random_rotation(rng)
            rotated = model(R @ p, R @ w, **COPPER_RIG)
            np.testing.assert_allclose(rotated[:3], R @ base[:3], atol=1e-12 * np.abs(base).max())
            np.testing.assert_allclose(rotated[3:], R @ base[3:], atol=1e-12 * np.abs(base).max())

    def test_multi_source_depends_on_relative_phase_only(self):
        p = np.array([[0.1, 0.1, 0.15], [-0.1, 0.1, 0.15]])
        w = np.array([[0, 1.0, 0], [0.5, 0, 1.0]])
        m, f = np.array([40.0, 30.0]), np.array([10.0, 10.0])
        base = induced_dipole_wrench_multi(p, w, m, f, 0.02, 5.8e7, phases=[0.0, 0.4])
        shifted = induced_dipole_wrench_multi(p, w, m, f, 0.02, 5.8e7, phases=[1.3, 1.7])
        np.testing.assert_allclose(shifted, base, rtol=1e-12)
        other = induced_dipole_wrench_multi(p, w, m, f, 0.02, 5.8e7, phases=[0.0, 2.0])
        assert np.max(np.abs(other - base)) > 0.05 * np.abs(base).max()

    @pytest.mark.parametrize("model", MODELS)
    def test_batch_and_single_calls_agree(self, model):
        rng = np.random.default_rng(11)
        p = rng.normal(size=(4, 5, 3)) * 0.1 + [0, 0, 0.2]
        w = rng.normal(size=(4, 5, 3))
        m = rng.uniform(1, 40, size=(4, 5))
        batch = model(p, w, m, 10.0, 0.02, 5.8e7)
        assert batch.shape == (4, 5, 6)
        for i in range(4):
            for j in range(5):
                np.testing.assert_allclose(batch[i, j], model(p[i, j], w[i, j], m[i, j], 10.0, 0.02, 5.8e7),
                                           rtol=1e-12, atol=1e-20)

    def test_directions(self):
        """Repulsion along i_rho; drag along the rotation (i_phi) for a right-handed spin."""
        w = np.array([0.0, 0.0, 1.0])
        wrench = induced_dipole_wrench([0.2, 0.0, 0.0], w, **COPPER_RIG)
        assert wrench[3] > 0  # pushed away from the source
        assert wrench[4] > 0  # dragged along z x x = +y


class TestBadInput:
    P, W = np.array([0.15, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])

    @pytest.mark.parametrize("model", MODELS + [canonical_position_wrench])
    @pytest.mark.parametrize("name, change", [
        ("radius", dict(radius=-0.02)),
        ("conductivity", dict(conductivity=-1.0)),
        ("axis", dict(axis=[0.0, 0.0, 0.0])),
        ("p", dict(p=[0.0, 0.0, 0.0])),
        ("p", dict(p=[np.nan, 0.0, 0.1])),
        ("axis", dict(axis=[0.0, np.inf, 1.0])),
        ("dipole_strength", dict(dipole_strength=-1.0)),
        ("freq_hz", dict(freq_hz=np.nan)),
        ("p", dict(p=[0.1, 0.2])),
    ])
    def test_value_error_names_the_argument(self, model, name, change):
        args = dict(p=self.P, axis=self.W, **COPPER_RIG)
        args.update(change)
        with pytest.raises(ValueError, match=name):
            model(**args)


def static_dipole_field(p, moment):
    """B = mu0/(4 pi) (3 n (n.m) - m)/rho^3 of a static dipole (written out again here)."""
    rho = np.linalg.norm(p)
    n = p / rho
    return MU0 / (4 * np.pi) * (3 * n * (n @ moment) - moment) / rho**3


class TestSpin:
    """A spinning sphere (physics.md section 9)."""

    P, AXIS = np.array([0.11, -0.04, 0.13]), np.array([0.3, -0.5, 0.8])

    def test_zero_spin_is_exactly_the_resting_model(self):
        p = np.array([[0.1, 0.1, 0.15], [-0.1, 0.1, 0.15], [0.05, -0.1, 0.14]])
        axes = np.array([[0, 1.0, 0], [0.5, 0, 1.0], [0.2, 0.3, -1.0]])
        m, f = np.array([40.0, 30.0, 20.0]), np.array([10.0, 10.0, 12.0])
        rest = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7)
        for spin in (None, np.zeros(3), [0.0, 0.0, 0.0]):
            np.testing.assert_array_equal(induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7,
                                                                      angular_velocity=spin),
                                          rest)
            np.testing.assert_array_equal(
                induced_dipole_wrench_unchecked(p, axes, m, f, 0.02, 5.8e7, np.zeros(3), angular_velocity=spin), rest)
        np.testing.assert_array_equal(induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG,
                                                            angular_velocity=np.zeros(3)),
                                      induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG))
        tiny = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7, angular_velocity=[0, 0, 1e-9])
        np.testing.assert_allclose(tiny, rest, rtol=1e-6)  # continuous at zero spin

    @pytest.mark.parametrize("spin_hz, spin_axis", [
        (3.0, [0.2, 0.5, 1.0]),  # slower than the field, tilted
        (-7.0, [0.0, 1.0, 0.3]),  # the other way
        (15.0, [0.3, -0.5, 0.8]),  # co-rotating faster than the field: the co-rotating part at -5 Hz
    ])
    def test_against_the_decay_modes_in_the_spinning_frame(self, spin_hz, spin_axis, time_domain):
        spin = 2 * np.pi * spin_hz * np.asarray(spin_axis) / np.linalg.norm(spin_axis)
        expected = induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG, angular_velocity=spin)
        rest = induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG)
        t, wrench = time_domain.wrench([self.P], [self.AXIS], [40.0], [10.0], time_domain.sphere_modes(0.02, 5.8e7),
                                       0.3, 0.1 / 4000, spin=spin)
        brute = time_domain.average_over_last(t, wrench, 0.1)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(brute, expected, rtol=1e-4, atol=1e-4 * scale)
        assert np.max(np.abs(expected - rest)) > 0.1 * scale  # the spin matters at these rates

    def test_two_frequencies_and_a_spin_against_the_decay_modes(self, time_domain):
        p = np.array([[0.1, 0.1, 0.15], [-0.1, 0.1, 0.15]])
        axes = np.array([[0, 1.0, 0], [0.5, 0, 1.0]])
        m, f = np.array([40.0, 30.0]), np.array([10.0, 15.0])
        spin = 2 * np.pi * 4.0 * np.array([0.6, 0.0, 0.8])
        expected = induced_dipole_wrench_multi(p, axes, m, f, 0.02, 5.8e7, angular_velocity=spin)
        t, wrench = time_domain.wrench(p, axes, m, f, time_domain.sphere_modes(0.02, 5.8e7), 0.4, 0.2 / 8000,
                                       spin=spin)
        brute = time_domain.average_over_last(t, wrench, 0.2)
        np.testing.assert_allclose(brute, expected, rtol=1e-4, atol=1e-4 * np.abs(expected).max())

    def test_static_source_against_the_decay_modes(self, time_domain):
        """f = 0: the static dipole M u brakes the spinning sphere; m_s x B with no 1/2."""
        spin = 2 * np.pi * 2.0 * np.array([0.0, 0.6, 0.8])
        expected = induced_dipole_wrench(self.P, self.AXIS, 40.0, 0.0, 0.02, 5.8e7, angular_velocity=spin)
        t, wrench = time_domain.wrench([self.P], [self.AXIS], [40.0], [0.0], time_domain.sphere_modes(0.02, 5.8e7),
                                       0.3, 0.5 / 4000, spin=spin)
        brute = time_domain.average_over_last(t, wrench, 0.05)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(brute, expected, rtol=1e-4, atol=1e-4 * scale)
        np.testing.assert_allclose(wrench[-1], expected, rtol=1e-4, atol=1e-4 * scale)  # constant in time
        np.testing.assert_array_equal(induced_dipole_wrench(self.P, self.AXIS, 40.0, 0.0, 0.02, 5.8e7), 0)

    @pytest.mark.parametrize("spin_axis", [[0.0, 0.0, 1.0], [0.6, -0.3, 0.2], [1.0, 2.0, -0.5]])
    def test_static_field_braking_at_low_spin(self, spin_axis):
        """tau . s = -(2 pi/15) sigma a^5 Omega |B_perp|^2 for X = Omega mu0 sigma a^2 << 1."""
        a, sigma, rate = 0.02, 5.8e7, 0.3
        x = rate * MU0 * sigma * a**2
        assert x < 0.01
        s = np.asarray(spin_axis) / np.linalg.norm(spin_axis)
        b = static_dipole_field(self.P, rotating_dipole(0.0, 40.0, self.AXIS, 0.0))
        b_perp = b - s * (s @ b)
        braking = -(2 * np.pi / 15) * sigma * a**5 * rate * (b_perp @ b_perp)
        wrench = induced_dipole_wrench(self.P, self.AXIS, 40.0, 0.0, a, sigma, angular_velocity=rate * s)
        assert wrench[:3] @ s == pytest.approx(braking, rel=x)
        reverse = induced_dipole_wrench(self.P, self.AXIS, 40.0, 0.0, a, sigma, angular_velocity=-rate * s)
        assert reverse[:3] @ s == pytest.approx(-braking, rel=x)

    def test_static_field_normal_to_the_spin_only_brakes(self):
        a, sigma, rate = 0.02, 5.8e7, 0.3
        b = static_dipole_field(self.P, rotating_dipole(0.0, 40.0, self.AXIS, 0.0))
        s = np.cross(b, [0.0, 0.0, 1.0])
        s /= np.linalg.norm(s)  # normal to B: B_perp = B
        wrench = induced_dipole_wrench(self.P, self.AXIS, 40.0, 0.0, a, sigma, angular_velocity=rate * s)
        braking = -(2 * np.pi / 15) * sigma * a**5 * rate * (b @ b)
        x = rate * MU0 * sigma * a**2
        np.testing.assert_allclose(wrench[:3], braking * s, rtol=0, atol=x * abs(braking))

    @pytest.mark.parametrize("spin_over_source", [1.0, 0.5, 2.0, -1.0])
    def test_on_the_axis_the_field_is_circular_and_the_spin_shifts_its_frequency(self, spin_over_source):
        """On a source's axis the field is circular about it: a sphere spinning about that axis at Omega
        sees it at f - Omega/2 pi only, so tau = (beta''(f - Omega/2pi)/(4 pi)) T0 and f_rho = -(3 beta'/(8 pi)) 2 F0
        at that shifted frequency (physics.md section 2); co-rotating with the field: no torque, no force."""
        m, f, r, sigma, rho = 40.0, 10.0, 0.02, 5.8e7, 0.15
        w = self.AXIS / np.linalg.norm(self.AXIS)
        spin = spin_over_source * 2 * np.pi * f * w
        wrench = induced_dipole_wrench(rho * w, w, m, f, r, sigma, angular_velocity=spin)
        seen_hz = f * (1 - spin_over_source)
        beta = polarizability_of_x(2 * np.pi * abs(seen_hz) * MU0 * sigma * r**2)
        beta = beta if seen_hz >= 0 else np.conj(beta)
        t0 = MU0 * m**2 * r**3 / rho**6
        rest = induced_dipole_wrench(rho * w, w, m, f, r, sigma)
        np.testing.assert_allclose(wrench[:3], beta.imag / (4 * np.pi) * t0 * w, rtol=1e-10,
                                   atol=1e-12 * abs(rest).max())
        np.testing.assert_allclose(wrench[3:], -3 * beta.real / (8 * np.pi) * 2 * t0 / rho * w, rtol=1e-10,
                                   atol=1e-12 * abs(rest).max())
        if spin_over_source == 1.0:
            assert np.abs(wrench).max() < 1e-12 * np.abs(rest).max()

    def test_rotating_the_configuration_rotates_the_wrench(self):
        rng = np.random.default_rng(3)
        spin = np.array([3.0, -20.0, 41.0])
        base = induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG, angular_velocity=spin)
        for _ in range(3):
            R = random_rotation(rng)
            turned = induced_dipole_wrench(R @ self.P, R @ self.AXIS, **COPPER_RIG, angular_velocity=R @ spin)
            np.testing.assert_allclose(turned[:3], R @ base[:3], atol=1e-12 * np.abs(base).max())
            np.testing.assert_allclose(turned[3:], R @ base[3:], atol=1e-12 * np.abs(base).max())

    def test_batch(self):
        spins = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 30.0], [10.0, -5.0, 2.0]])
        batch = induced_dipole_wrench(np.broadcast_to(self.P, (3, 3)), self.AXIS, 40.0, 10.0, 0.02, 5.8e7,
                                      angular_velocity=spins)
        for k in range(3):
            np.testing.assert_allclose(batch[k], induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG,
                                                                       angular_velocity=spins[k]), rtol=1e-12)

    @pytest.mark.parametrize("spin", [[np.nan, 0.0, 1.0], [1.0, 2.0]])
    def test_bad_spin(self, spin):
        with pytest.raises(ValueError, match="angular_velocity"):
            induced_dipole_wrench(self.P, self.AXIS, **COPPER_RIG, angular_velocity=spin)


def periodic_grid(period, n):
    """n uniform samples over one period [s]: their mean is the exact average of any trigonometric
    polynomial of period ``period`` with no harmonic of order >= n."""
    return np.arange(n) * period / n


class TestInstantaneous:
    """instantaneous_induced_dipole_wrench: its averages, and the beat of distinct frequencies."""

    P = np.array([[0.1, 0.1, 0.12], [-0.1, 0.1, 0.12], [0.1, -0.1, 0.12]])
    AXES = np.array([[0, 1.0, 0], [0.5, 0, 1.0], [0.3, -0.8, 0.2]])
    M = np.array([40.0, 30.0, 25.0])

    @pytest.mark.parametrize("freqs, period, spin", [
        ([9.5, 10.5, 10.5], 2.0, None),  # 10.5 Hz pair interferes, 9.5 Hz adds
        ([10.0, 11.0, 0.0], 1.0, [0.0, 0.0, 2.0]),  # with a static source and a spin
        ([10.0, 10.0, 10.0], 0.1, [5.0, -3.0, 1.0]),  # all interfere
    ])
    def test_average_over_a_common_period_is_the_averaged_model(self, freqs, period, spin):
        f = np.asarray(freqs)
        t = periodic_grid(period, 2000)
        series = instantaneous_induced_dipole_wrench(t, self.P, self.AXES, self.M, f, 0.02, 5.8e7,
                                                     angular_velocity=spin)
        assert series.shape == (2000, 6)
        averaged = induced_dipole_wrench_multi(self.P, self.AXES, self.M, f, 0.02, 5.8e7, angular_velocity=spin)
        np.testing.assert_allclose(series.mean(axis=0), averaged, rtol=1e-10, atol=1e-10 * np.abs(averaged).max())
        assert np.abs(series - averaged).max() > 0.5 * np.abs(averaged).max()  # it does oscillate

    def test_distinct_frequencies_add_and_equal_ones_interfere(self):
        t = periodic_grid(2.0, 2000)
        def mean(f, k=slice(None)):
            return instantaneous_induced_dipole_wrench(t, self.P[k], self.AXES[k], self.M[k], np.asarray(f), 0.02,
                                                       5.8e7).mean(axis=0)
        both = mean([9.5, 10.5], slice(0, 2))
        alone = mean([9.5], slice(0, 1)) + mean([10.5], slice(1, 2))
        np.testing.assert_allclose(both, alone, rtol=1e-10, atol=1e-12 * np.abs(both).max())
        same = mean([10.0, 10.0], slice(0, 2))
        apart = mean([10.0], slice(0, 1)) + mean([10.0], slice(1, 2))
        assert np.abs(same - apart).max() > 0.05 * np.abs(same).max()

    def test_the_cross_term_beats_at_the_difference_frequency(self):
        """W12(t) - W1(t) - W2(t) has lines only at |f1 - f2| and f1 + f2; its beat line is
        Re(C e^{-i (w1 - w2) t}) with C = 1/2 (m1 x conj B2 + conj(m2) x B1) (torque) and
        C_i = 1/2 sum_j (m1_j conj(G2_ij) + conj(m2_j) G1_ij) (force), from the phasors written out here."""
        f1, f2, period, n = 10.5, 9.5, 2.0, 4000
        t = periodic_grid(period, n)
        p, axes, m = self.P[:2], self.AXES[:2], self.M[:2]
        def series(k, f):
            return instantaneous_induced_dipole_wrench(t, p[k], axes[k], m[k], np.asarray(f), 0.02, 5.8e7)
        cross_term = series(slice(0, 2), [f1, f2]) - series(slice(0, 1), [f1]) - series(slice(1, 2), [f2])
        spectrum = np.fft.rfft(cross_term, axis=0) / n
        bin_hz = 1.0 / period
        lines = {int(round(abs(f1 - f2) / bin_hz)), int(round((f1 + f2) / bin_hz))}
        others = [k for k in range(len(spectrum)) if k not in lines]
        scale = np.abs(spectrum).max()
        assert np.abs(spectrum[others]).max() < 1e-10 * scale  # no DC: the cross term averages to zero
        beat = 2 * np.conj(spectrum[int(round(abs(f1 - f2) / bin_hz))])  # C of Re(C e^{-i dw t})
        # The phasors, with the field and gradient of the dipoles written out (central differences).
        moments = [rotating_dipole_phasor(m[k], axes[k]) for k in range(2)]
        fields = [static_dipole_field(p[k], moments[k]) for k in range(2)]
        eps = 1e-7
        grads = [np.array([(static_dipole_field(p[k] + eps * e, moments[k])
                            - static_dipole_field(p[k] - eps * e, moments[k])) / (2 * eps) for e in np.eye(3)])
                 for k in range(2)]
        induced = [4 * np.pi * 0.02**3 / MU0 * polarizability(f, 0.02, 5.8e7) * fields[k]
                   for k, f in enumerate((f1, f2))]
        torque = 0.5 * (np.cross(induced[0], np.conj(fields[1])) + np.cross(np.conj(induced[1]), fields[0]))
        force = 0.5 * (np.conj(grads[1]) @ induced[0] + grads[0] @ np.conj(induced[1]))
        np.testing.assert_allclose(beat, np.concatenate([torque, force]), rtol=0, atol=1e-6 * np.abs(beat).max())

    def test_matches_the_decay_modes_at_every_instant(self, time_domain):
        """The steady-state series against the decay modes integrated in time (a second method)."""
        f = np.array([10.0, 11.0, 11.0])
        spin = np.array([0.0, 4.0, 9.0])
        t, brute = time_domain.wrench(self.P, self.AXES, self.M, f, time_domain.sphere_modes(0.02, 5.8e7), 0.3,
                                      0.1 / 4000, spin=spin)
        model = instantaneous_induced_dipole_wrench(t[-2000:], self.P, self.AXES, self.M, f, 0.02, 5.8e7,
                                                    angular_velocity=spin)
        np.testing.assert_allclose(brute[-2000:], model, rtol=0, atol=1e-3 * np.abs(model).max())

    def test_bad_times(self):
        with pytest.raises(ValueError, match="t must"):
            instantaneous_induced_dipole_wrench(np.zeros((2, 2)), self.P, self.AXES, self.M, [10.0] * 3, 0.02, 5.8e7)


def fibonacci_directions(n):
    """n unit vectors spread over the sphere."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    return np.stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z], axis=1)


class TestBeat:
    """What the raft feels of two coils at distinct frequencies (physics.md section 9): the rig (coils at
    z = -0.15 m, (+-0.1, +-0.1) m), a copper sphere r = 20 mm at z = -0.03 m, M = 40 A m^2 on two coils,
    every pair of 24 axis directions, sphere positions over the central 0.1 x 0.1 m, a raft of 0.5 kg.

    Measured (pytest -s tests/physics/test_wrench_model.py::TestBeat), 9.5/10.5 Hz (10/11 Hz): planar
    beat force at 1 Hz largest 2.4e-4 N (2.5e-4), median 4.2e-5 N (4.4e-5), largest at the centre
    1.1e-4 N; raft motion F/(m (2 pi df)^2) largest 12 um (13 um), median 2.1 um (2.2 um), the same with
    every line of the oscillating force (the beat dominates); beat yaw torque largest 1.2e-5 N m (1.3e-5),
    0.04 deg of yaw for the HDPE raft disc with the sphere. physics.md's estimate (5 um for 1e-4 N) is
    right in size; the worst axis pairs beat at twice that force.
    """

    COILS = np.array([[0.1, 0.1, -0.15], [-0.1, 0.1, -0.15], [-0.1, -0.1, -0.15], [0.1, -0.1, -0.15]])
    MASS = 0.5

    @pytest.mark.parametrize("f1, f2", [(9.5, 10.5), (10.0, 11.0)])
    def test_beat_force_and_raft_motion(self, f1, f2):
        df = abs(f1 - f2)
        period = 1.0 / df if (f1 / df).is_integer() else 2.0 / df  # a common period of f1, f2
        n = 256 if period <= 1.0 else 512  # above twice the highest line, 2 (f1 + f2)
        t = periodic_grid(period, n)
        line = int(round(df * period))  # the beat's bin
        w = 2 * np.pi * np.arange(n // 2 + 1) / period
        directions = fibonacci_directions(24)
        axes = np.stack([np.repeat(directions, 24, axis=0), np.tile(directions, (24, 1))], axis=1)  # (576, 2, 3)
        beats, motions, torques, averaged, centre = [], [], [], [], []
        for x in (-0.05, 0.0, 0.05):
            for y in (-0.05, 0.0, 0.05):
                for pair in ((0, 1), (0, 2)):  # adjacent and diagonal coils
                    p = np.array([x, y, -0.03]) - self.COILS[list(pair)]
                    series = instantaneous_induced_dipole_wrench(t, np.broadcast_to(p, axes.shape), axes, [40.0, 40.0],
                                                                 [f1, f2], 0.02, 5.8e7)  # (576, n, 6)
                    spectrum = np.fft.rfft(series, axis=1) / n  # (576, bins, 6)
                    c = 2 * spectrum[:, line, 3:5]  # planar beat force Re(c e^{i dw t}), a complex 2-vector
                    peak = np.sqrt(0.5 * (np.sum(np.abs(c) ** 2, axis=1) + np.abs(np.sum(c * c, axis=1))))
                    # Raft motion under the whole oscillating planar force: x_k = -F_k/(m w_k^2), inverse DFT.
                    x_bins = -spectrum[..., 3:5] / (self.MASS * np.where(w > 0, w, np.inf)[None, :, None] ** 2)
                    motion = np.linalg.norm(np.fft.irfft(x_bins * n, n, axis=1), axis=2).max(axis=1)
                    beats.append(peak)
                    motions.append(motion)
                    torques.append(2 * np.abs(spectrum[:, line, 2]))
                    averaged.append(np.linalg.norm(spectrum[:, 0, 3:5].real, axis=1))
                    if x == y == 0.0:
                        centre.append(peak)
        beats, motions, torques, averaged = (np.concatenate(a) for a in (beats, motions, torques, averaged))
        formula = beats / (self.MASS * (2 * np.pi * df) ** 2)
        inertia = solid_cylinder(0.06, 0.02, 950.0).inertia[2, 2] + solid_sphere(0.02, 8960.0).inertia[2, 2]
        yaw = torques.max() / (inertia * (2 * np.pi * df) ** 2)
        print(f"\n{f1}/{f2} Hz, M = 40 A m^2 on two coils, Cu r = 20 mm at z = -0.03 m, raft {self.MASS} kg: "
              f"planar beat force largest {beats.max():.3g} N, median {np.median(beats):.3g} N (at the centre: "
              f"largest {np.max(centre):.3g} N); raft motion F/(m (2 pi df)^2) largest {formula.max() * 1e6:.3g} um, "
              f"median {np.median(formula) * 1e6:.3g} um; with every line of the oscillating force largest "
              f"{motions.max() * 1e6:.3g} um; beat yaw torque largest {torques.max():.3g} N m, "
              f"{np.degrees(yaw):.2g} deg of yaw (I = {inertia:.3g} kg m^2, the HDPE raft disc and the sphere); "
              f"averaged planar force largest {averaged.max():.3g} N")
        assert 1e-5 < beats.max() < 2 * averaged.max()  # the beat is real, of the size of the averaged forces
        assert motions.max() < 30e-6  # micrometres: small against the 0.25 mm tracking target
        np.testing.assert_allclose(motions, formula, rtol=0.05, atol=0.02 * formula.max())  # the beat line dominates
