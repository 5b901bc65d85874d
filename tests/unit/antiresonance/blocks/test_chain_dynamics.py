"""The plain model of eq. (1)-(3) against the paper's numbers and closed forms (no FMI)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, Rk4Integrator, mass_perturbation

HZ = 2 * np.pi
A_DRIVE = 30e-6  # N*m, section 3


@pytest.fixture(scope="module")
def wet():
    return LinkChain()


@pytest.fixture(scope="module")
def dry():
    return LinkChain(ChainParameters(water=False))


def test_fluid_coefficients_use_half_link_length(wet):
    # paper-notes 1: c_t ~ 6.27e-4 kg/s and c_n ~ 9.06e-3 kg/s with l_i = l/(2n) = 1/60 m
    assert wet.c_t == pytest.approx(np.full(3, 6.27e-4), rel=2e-3)
    assert wet.c_n == pytest.approx(np.full(3, 9.06e-3), rel=2e-3)


@pytest.mark.parametrize("masses", [None, mass_perturbation(0.3)])
def test_F_places_link_centres_on_a_connected_chain_about_the_centre_of_mass(masses):
    params = ChainParameters() if masses is None else ChainParameters(masses=masses)
    c = LinkChain(params)
    # neighbouring link ends coincide: x_i - x_{i+1} = -(l_i cos th_i + l_{i+1} cos th_{i+1})  <=>  C F = A L
    np.testing.assert_allclose(c.C @ c.F, c.A @ np.diag(params.half_lengths), atol=1e-15)
    # (x, y) is the centre of mass: sum_i m_i F_ij = 0
    np.testing.assert_allclose(np.asarray(params.masses) @ c.F, 0, atol=1e-18)


def test_inertia_damping_and_coupling_matrices_follow_their_definitions(wet):
    # J = L M L/3 + F^T M F, D = L C_n L/3 + F^T C_n F, Lambda = F^T C_o + diag(F^T C_t e), with the
    # paper's nominal numbers written out here rather than taken from the model
    m_o, l_o = 0.0013 / 3, 0.1 / 6
    M, L = np.eye(3) * m_o, np.eye(3) * l_o
    Cn, Ct = np.eye(3) * wet.c_n[0], np.eye(3) * wet.c_t[0]
    F = wet.F
    np.testing.assert_allclose(wet.J, L @ M @ L / 3 + F.T @ M @ F, rtol=1e-12)
    np.testing.assert_allclose(wet.D, L @ Cn @ L / 3 + F.T @ Cn @ F, rtol=1e-12)
    np.testing.assert_allclose(wet.Lambda, F.T @ (Cn - Ct) + np.diag(F.T @ Ct @ np.ones(3)), rtol=1e-12, atol=1e-20)
    # the head link's own inertia m l^2/3 sits on the diagonal of J, plus translation of its centre
    assert wet.J[0, 0] == pytest.approx(m_o * l_o**2 / 3 + m_o * (F[:, 0] @ F[:, 0]), rel=1e-12)


def test_uniform_chain_has_Fte_zero_and_paper_stiffness_shortcut(wet):
    # section 3.2: F^T e = 0 for equal masses, so K = v_x c_o F^T + k_o C^T C
    np.testing.assert_allclose(wet.F.T @ np.ones(3), 0, atol=1e-15)
    co = wet.c_o[0]
    np.testing.assert_allclose(wet.stiffness(-0.05), -0.05 * co * wet.F.T + 2e-5 * wet.C.T @ wet.C, atol=1e-18)
    np.testing.assert_allclose(wet.thrust_matrix(3.0), 1j * 3.0 * co * (wet.F.T - wet.F) / 2, atol=1e-18)


def test_dry_resonances_and_antiresonance_match_paper(dry):
    f1, f2 = dry.undamped_resonances()
    (fa,) = dry.undamped_antiresonances()
    assert f1 == pytest.approx(2.5, rel=0.03)
    assert f2 == pytest.approx(5.8, rel=0.03)
    assert fa == pytest.approx(3.2, rel=0.03)


def test_dry_transfer_peaks_and_dip_sit_at_those_frequencies(dry):
    # independent of the eigen-solvers: |P(jw)| on a fine grid
    f = np.linspace(1.0, 8.0, 14001)
    gain = np.abs(dry.transfer(HZ * f))
    inner = (gain[1:-1] > gain[:-2]) & (gain[1:-1] > gain[2:])
    dips = (gain[1:-1] < gain[:-2]) & (gain[1:-1] < gain[2:])
    np.testing.assert_allclose(f[1:-1][inner], dry.undamped_resonances(), atol=1e-3)
    np.testing.assert_allclose(f[1:-1][dips], dry.undamped_antiresonances(), atol=1e-3)


@pytest.mark.parametrize("vx", [0.0, -0.05, -0.1])
def test_wet_phase_at_3hz_about_minus_50_degrees(wet, vx):
    phase = np.degrees(np.angle(wet.transfer(HZ * 3.0, vx)[0]))
    assert phase == pytest.approx(-50, abs=5)


def test_water_damps_the_first_resonance_peak_away(wet):
    f = np.linspace(1.5, 3.5, 2001)
    for vx in (0.0, -0.05, -0.1):
        gain = np.abs(wet.transfer(HZ * f, vx))
        peaks = (gain[1:-1] > gain[:-2]) & (gain[1:-1] > gain[2:])
        assert not peaks.any(), f"a peak near 2.5 Hz survives at v_x = {vx}"


def test_rhs_matches_equation_1_assembled_directly(wet):
    # eq. (1) written as one linear system [D-block; J-block] with the theta-dependent matrix
    rng = np.random.default_rng(1)
    n, c = 3, wet
    e = np.ones(n)
    Co, Ct, Cn = np.diag(c.c_o), np.diag(c.c_t), np.diag(c.c_n)
    for _ in range(5):
        s = rng.normal(scale=0.4, size=2 * n + 4)
        th, dth, v = s[:n], s[n : 2 * n], s[2 * n : 2 * n + 2]
        u = rng.normal(scale=3e-5)
        big = np.zeros((n + 2, n + 2))
        big[:n, :n] = c.D
        big[:n, n] = c.Lambda @ th
        big[:n, n + 1] = -c.F.T @ Cn @ e
        big[n, :n] = th @ c.Lambda.T
        big[n, n] = e @ Ct @ e + th @ Co @ th
        big[n, n + 1] = -th @ Co @ e
        big[n + 1, :n] = -e @ Cn @ c.F
        big[n + 1, n] = -e @ Co @ th
        big[n + 1, n + 1] = e @ Cn @ e
        rhs = np.concatenate([c.B * u - c.spring @ th, [0, 0]]) - big @ np.concatenate([dth, v])
        mass = np.zeros((n + 2, n + 2))
        mass[:n, :n] = c.J
        mass[n, n] = mass[n + 1, n + 1] = c.m
        acc = np.linalg.solve(mass, rhs)
        d = c.rhs(s, u)
        np.testing.assert_allclose(d[n : 2 * n + 2], acc, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(d[:n], dth)
        np.testing.assert_allclose(d[2 * n + 2 :], v)


def test_dry_chain_conserves_energy_and_rings_at_its_modes(dry):
    state = dry.rest_state(theta=np.array([0.3, 0.0, -0.2]))
    e0 = dry.energy(state)
    integrator = Rk4Integrator(dry)
    h, steps = 1e-3, 10_000
    phi1 = np.empty(steps)
    energies = np.empty(steps)
    for k in range(steps):
        state = integrator.advance(state, 0.0, h)
        phi1[k] = state[0] - state[1]
        energies[k] = dry.energy(state)
    assert np.max(np.abs(energies / e0 - 1)) < 1e-6
    spectrum = np.abs(np.fft.rfft(phi1 * np.hanning(steps)))
    freqs = np.fft.rfftfreq(steps, h)
    peaks = [i for i in range(1, len(spectrum) - 1)
             if spectrum[i] > spectrum[i - 1] and spectrum[i] > spectrum[i + 1] and spectrum[i] > 0.05 * spectrum.max()]
    np.testing.assert_allclose(freqs[peaks], dry.undamped_resonances(), atol=0.15)  # FFT bin 0.1 Hz


def test_averaged_speed_converges_to_negative_speed_in_paper_iterations(wet):
    swim = wet.averaged_speed(HZ * 2.0, A_DRIVE)
    assert swim.vx < 0
    assert 10 <= swim.iterations <= 40
    assert wet.mean_acceleration(HZ * 2.0, swim.vx, A_DRIVE) == pytest.approx(0, abs=1e-12)
    # stable equilibrium: alpha_x falls through zero (Fig. 4)
    assert wet.mean_acceleration(HZ * 2.0, swim.vx - 0.01, A_DRIVE) > 0
    assert wet.mean_acceleration(HZ * 2.0, swim.vx + 0.01, A_DRIVE) < 0


def test_averaging_agrees_with_simulating_equation_1_at_2hz(wet):
    sol = solve_ivp(lambda t, x: wet.rhs(x, A_DRIVE * math.sin(HZ * 2 * t)), (0, 10), wet.rest_state(),
                    rtol=1e-8, atol=1e-11, dense_output=True)
    t = np.linspace(5, 10, 20001)[:-1]
    x = sol.sol(t)
    simulated = x[6].mean()
    assert simulated == pytest.approx(-0.065, rel=0.05)  # Fig. 2
    assert wet.averaged_speed(HZ * 2.0, A_DRIVE).vx == pytest.approx(simulated, abs=0.003)  # Fig. 5


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="m2 must be a finite mass"):
        LinkChain(ChainParameters(masses=(1e-4, -1.0, 1e-4)))
    with pytest.raises(ValueError, match="length must be finite"):
        LinkChain(ChainParameters(length=float("nan")))


@pytest.mark.parametrize("masses", [None, mass_perturbation(0.3), (3e-4, 2e-4, 4e-4, 3e-4)])
def test_generated_rk4_step_is_classical_rk4_of_the_rhs(masses):
    chain = LinkChain(ChainParameters() if masses is None else ChainParameters(masses=masses))
    rng = np.random.default_rng(7)

    def rk4(x, u, h):  # the textbook scheme on the readable numpy right-hand side
        k1 = chain.rhs(x, u)
        k2 = chain.rhs(x + h / 2 * k1, u)
        k3 = chain.rhs(x + h / 2 * k2, u)
        k4 = chain.rhs(x + h * k3, u)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    integrator = Rk4Integrator(chain, max_substep=1e-3)
    for h in (1e-4, 1e-3, 2.5e-3):  # 2.5 ms: three substeps of 0.8333 ms
        x = rng.normal(scale=0.3, size=chain.state_size)
        expected = x
        for _ in range(math.ceil(h / 1e-3 - 1e-9)):
            expected = rk4(expected, 2e-5, h / math.ceil(h / 1e-3 - 1e-9))
        np.testing.assert_allclose(integrator.advance(x, 2e-5, h), expected, rtol=1e-12, atol=1e-15)
