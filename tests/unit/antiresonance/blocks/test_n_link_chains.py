"""The n-link chain (n = 3, 4, 5) of eq. (1) against its definitions, written out here independently
of blocks/chain_dynamics.py: the matrices, energy conservation of the dry chain, the undamped
resonances / anti-resonances of P(jw), the generated RK4 and the averaging for n = 4, 5."""

import math

import numpy as np
import pytest
import scipy.linalg

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, Rk4Integrator

HZ = 2 * np.pi
# the paper's leech (section 2): total mass, body length, joint stiffness, fluid
M_TOTAL, ELL, K_O, WIDTH = 0.0013, 0.1, 2e-5, 0.008
RHO, MU, C_T, C_N, VN_BAR = 997.8, 0.001, 0.45, 2.27, 0.03
LINKS = (3, 4, 5)


def even_chain(n: int, water: bool = True) -> LinkChain:
    return LinkChain(ChainParameters(masses=(M_TOTAL / n,) * n, water=water))


def paper_matrices(n: int, water: bool = True) -> dict[str, np.ndarray]:
    """Eq. (1)'s matrices from their definitions in section 2, entry by entry."""
    A, C = np.zeros((n - 1, n)), np.zeros((n - 1, n))
    for i in range(n - 1):  # (i, i) entries one, (i, i+1) entries one (A) or minus one (C)
        A[i, i] = C[i, i] = 1.0
        A[i, i + 1], C[i, i + 1] = 1.0, -1.0
    l_o = ELL / (2 * n)  # half link length (paper-notes 1)
    c_t = 5.4 * C_T * l_o * math.sqrt(RHO * MU * VN_BAR * WIDTH) if water else 0.0
    c_n = C_N * RHO * VN_BAR * WIDTH * l_o if water else 0.0
    M, L = (M_TOTAL / n) * np.eye(n), l_o * np.eye(n)
    Ct, Cn = c_t * np.eye(n), c_n * np.eye(n)
    Minv = np.linalg.inv(M)
    F = Minv @ C.T @ np.linalg.inv(C @ Minv @ C.T) @ A @ L
    e = np.ones(n)
    return {
        "A": A, "C": C, "F": F, "L": L, "M": M,
        "J": L @ M @ L / 3 + F.T @ M @ F,
        "D": L @ Cn @ L / 3 + F.T @ Cn @ F,
        "Lambda": F.T @ (Cn - Ct) + np.diag(F.T @ Ct @ e),
        "spring": K_O * C.T @ C,
        "B": np.eye(n)[0] - np.eye(n)[1],  # torque on link 1, reaction on link 2
    }


@pytest.mark.parametrize("n", LINKS)
@pytest.mark.parametrize("water", [True, False])
def test_chain_matrices_are_those_of_equation_1(n, water):
    chain, ref = even_chain(n, water), paper_matrices(n, water)
    for name in ("A", "C", "F", "J", "D", "Lambda", "spring", "B"):
        scale = np.abs(ref[name]).max()  # 0 for D and Lambda without water: then they must be exactly 0
        np.testing.assert_allclose(getattr(chain, name), ref[name], rtol=1e-12, atol=1e-13 * scale, err_msg=name)


@pytest.mark.parametrize("n", LINKS)
def test_F_places_the_link_centres_of_a_straight_chain_about_its_centre_of_mass(n):
    # straight along x with the head at -x: link i's centre sits at -(n + 1 - 2i) l_o from the
    # centre of mass, and x_i = x - (F cos theta)_i, so F e = (n + 1 - 2i) l_o
    F, l_o = paper_matrices(n)["F"], ELL / (2 * n)
    np.testing.assert_allclose(F @ np.ones(n), (n + 1 - 2 * np.arange(1, n + 1)) * l_o, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(even_chain(n).F.T @ np.ones(n), 0, atol=1e-15)  # F^T e = 0 for equal masses


def dry_energy(state: np.ndarray, n: int) -> float:
    """Kinetic + spring energy from the links themselves: centre velocities (v_x, v_y - (F theta_dot)_i)
    to first order in theta, spin inertia m_i l_i^2/3, springs k (theta_i - theta_(i+1))^2/2."""
    ref = paper_matrices(n, water=False)
    theta, dtheta, (vx, vy) = state[:n], state[n : 2 * n], state[2 * n : 2 * n + 2]
    m_i, l_o = M_TOTAL / n, ELL / (2 * n)
    centre_vy = vy - ref["F"] @ dtheta
    kinetic = 0.5 * m_i * np.sum(vx**2 + centre_vy**2) + 0.5 * (m_i * l_o**2 / 3) * np.sum(dtheta**2)
    return float(kinetic + 0.5 * K_O * np.sum(np.diff(theta) ** 2))


@pytest.mark.parametrize("n", LINKS)
def test_dry_chain_without_input_conserves_its_energy(n):
    chain = even_chain(n, water=False)
    rng = np.random.default_rng(n)
    state = chain.rest_state(theta=rng.normal(scale=0.2, size=n))
    state[n : 2 * n] = rng.normal(scale=1.0, size=n)
    state[2 * n : 2 * n + 2] = (0.01, -0.02)
    e0 = dry_energy(state, n)
    integrator = Rk4Integrator(chain, max_substep=2.5e-4)  # RK4 error ~ (w h)^4 on the 14 Hz mode of n = 5
    drift = 0.0
    for _ in range(500):
        state = integrator.advance(state, 0.0, 0.01)
        drift = max(drift, abs(dry_energy(state, n) / e0 - 1))
    assert drift < 1e-6
    assert chain.energy(state) == pytest.approx(dry_energy(state, n), rel=1e-12)


def undamped_modes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(resonances, anti-resonances) in Hz: the generalized eigenproblems (K - w^2 J) theta = 0 of
    the free chain, and of the chain with joint 1 locked (theta1 = theta2), without the rigid rotation."""
    ref = paper_matrices(n, water=False)
    K, J = ref["spring"], ref["J"]
    locked = np.zeros((n, n - 1))  # theta = T psi with theta1 = theta2 = psi1
    locked[0, 0] = locked[1, 0] = 1.0
    locked[2:, 1:] = np.eye(n - 2)
    free = scipy.linalg.eigh(K, J, eigvals_only=True)
    held = scipy.linalg.eigh(locked.T @ K @ locked, locked.T @ J @ locked, eigvals_only=True)
    to_hz = lambda lam: np.sqrt(lam[lam > 1e-9 * lam.max()]) / HZ  # noqa: E731 (rigid rotation: lam = 0)
    return to_hz(free), to_hz(held)


@pytest.mark.parametrize("n", LINKS)
def test_undamped_resonances_and_antiresonances_solve_the_generalized_eigenproblems(n):
    resonances, antiresonances = undamped_modes(n)
    dry = even_chain(n, water=False)
    assert resonances.size == n - 1 and antiresonances.size == n - 2
    np.testing.assert_allclose(dry.undamped_resonances(), resonances, rtol=1e-9)
    np.testing.assert_allclose(dry.undamped_antiresonances(), antiresonances, rtol=1e-9)
    # poles and zeros of a collocated (driving-point) transfer interlace
    assert np.all(resonances[:-1] < antiresonances) and np.all(antiresonances < resonances[1:])


@pytest.mark.parametrize("n", LINKS)
def test_dips_and_peaks_of_the_dry_gain_on_a_fine_grid_are_those_frequencies(n):
    resonances, antiresonances = undamped_modes(n)
    f = np.arange(1.0, 16.0, 5e-4)
    gain = np.abs(even_chain(n, water=False).transfer(HZ * f))
    inner = f[1:-1]
    peaks = inner[(gain[1:-1] > gain[:-2]) & (gain[1:-1] > gain[2:])]
    dips = inner[(gain[1:-1] < gain[:-2]) & (gain[1:-1] < gain[2:])]
    np.testing.assert_allclose(peaks, resonances, atol=5e-4)
    np.testing.assert_allclose(dips, antiresonances, atol=5e-4)


def test_longer_chains_have_resonances_and_antiresonances_of_their_own():
    # the 3-link chain's (paper: 2.5, 5.8 / 3.2 Hz) are not those of n = 4, 5: more modes, and the
    # first anti-resonance moves down towards the first resonance as the chain gets longer
    modes = {n: undamped_modes(n) for n in LINKS}
    np.testing.assert_allclose(modes[3][0], [2.5, 5.8], rtol=0.02)
    np.testing.assert_allclose(modes[3][1], [3.2], rtol=0.03)
    first_anti = [modes[n][1][0] for n in LINKS]
    assert first_anti[0] > first_anti[1] > first_anti[2]
    for n in (4, 5):
        assert abs(modes[n][1][0] / modes[3][1][0] - 1) > 0.1


@pytest.mark.parametrize("n", (4, 5))
def test_generated_rk4_step_is_classical_rk4_of_the_rhs_for_longer_chains(n):
    chain = even_chain(n)
    rng = np.random.default_rng(11)

    def rk4(x, u, h):
        k1 = chain.rhs(x, u)
        k2 = chain.rhs(x + h / 2 * k1, u)
        k3 = chain.rhs(x + h / 2 * k2, u)
        k4 = chain.rhs(x + h * k3, u)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    x = rng.normal(scale=0.3, size=chain.state_size)
    np.testing.assert_allclose(Rk4Integrator(chain).advance(x, 2e-5, 1e-3), rk4(x, 2e-5, 1e-3),
                               rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("n", (4, 5))
def test_rhs_of_longer_chains_is_equation_1_solved_for_the_accelerations(n):
    ref, chain = paper_matrices(n), even_chain(n)
    c_o = chain.c_o[0]
    rng = np.random.default_rng(n)
    e = np.ones(n)
    s = rng.normal(scale=0.3, size=2 * n + 4)
    th, dth, (vx, vy) = s[:n], s[n : 2 * n], s[2 * n : 2 * n + 2]
    Cn, Ct, Co = chain.c_n[0] * np.eye(n), chain.c_t[0] * np.eye(n), c_o * np.eye(n)
    u = 1.5e-5
    # rows of eq. (1), the theta-dependent left-hand side applied to (theta_dot, v_x, v_y)
    row_theta = ref["D"] @ dth + ref["Lambda"] @ th * vx - ref["F"].T @ Cn @ e * vy
    row_x = th @ ref["Lambda"].T @ dth + (e @ Ct @ e + th @ Co @ th) * vx - th @ Co @ e * vy
    row_y = -e @ Cn @ ref["F"] @ dth - e @ Co @ th * vx + e @ Cn @ e * vy
    d = chain.rhs(s, u)
    np.testing.assert_allclose(ref["J"] @ d[n : 2 * n], ref["B"] * u - ref["spring"] @ th - row_theta, rtol=1e-9,
                               atol=1e-18)
    assert M_TOTAL * d[2 * n] == pytest.approx(-row_x, rel=1e-9)
    assert M_TOTAL * d[2 * n + 1] == pytest.approx(-row_y, rel=1e-9)


@pytest.mark.parametrize(("n", "f_drive"), [(4, 2.5), (5, 2.0)])
def test_averaged_speed_of_longer_chains_agrees_with_simulating_equation_1(n, f_drive):
    chain, a = even_chain(n), 30e-6
    integrator, h = Rk4Integrator(chain), 1e-3
    state, vx = chain.rest_state(), []
    for k in range(12_000):  # 12 s; the last 6 s (whole periods) are steady
        state = integrator.advance(state, a * math.sin(HZ * f_drive * k * h), h)
        if k >= 6_000:
            vx.append(state[2 * n])
    simulated = float(np.mean(vx))
    assert simulated < -0.02  # it swims, towards -x
    assert chain.averaged_speed(HZ * f_drive, a).vx == pytest.approx(simulated, rel=0.05)
