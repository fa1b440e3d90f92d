"""Closed-form cases: the whole pipeline (spec -> URDF -> Pinocchio -> linear model -> modes,
frequency responses, sag) against textbook formulas derived here for each geometry.

1. A vertical prismatic mass-spring-damper on the platform (rigid wheels, input z_s).
2. A torsional pendulum about a horizontal axis, with and without gravity stiffness.
3. A quarter car (isolator on a tyre) whose arm is decoupled from vertical motion.
4. The static sag of a pendulum, rigid and on the isolator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_link, make_spec

from platvib.analysis.frf import frf
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.errors import UnstableError

#: Relative tolerance of the issue for closed-form quantities.
REL = 1e-9
G = 9.81
FREQ_HZ = np.geomspace(0.1, 100.0, 400)


def assert_rel(actual, expected, rel=REL, what=""):
    """Element-wise relative error |a - e| <= rel |e| (complex allowed, no absolute floor)."""
    actual = np.asarray(actual)
    expected = np.asarray(expected)
    assert actual.shape == expected.shape, what
    err = np.abs(actual - expected) / np.abs(expected)
    assert np.all(err <= rel), f"{what}: worst relative error {err.max():.3g} > {rel:g}"


# --------------------------------------------------------------------------- 1-DOF prismatic

M1, K1, C1 = 2.5, 4.0e4, 30.0  # kg, N/m, N s/m: f_n = 20.1 Hz, zeta = 0.0474


def _prismatic(damping=C1, damping_ratio=None, gravity=G):
    # alpha = 0, theta = 0: the row slides along z_0 = the platform's vertical axis
    link = make_link(
        "prismatic",
        d=0.15,
        mass=M1,
        com=(0.0, 0.0, 0.0),
        inertia=(0.01, 0.01, 0.01),
        stiffness=K1,
        damping=damping,
        damping_ratio=damping_ratio,
    )
    return make_spec([link], platform_mass=120.0, gravity=gravity)


def test_prismatic_linear_model_is_the_textbook_one():
    lin = linearize(_prismatic(), [0.0])
    assert lin.input_name == "z_s"
    assert lin.free_names == ("d1",)
    assert_rel(lin.M, [[M1]], 1e-12, "M")
    assert_rel(lin.K, [[K1]], 1e-12, "K (a vertical slider has no gravity stiffness)")
    assert_rel(lin.C, [[C1]], 1e-12, "C")
    assert_rel(lin.b_m, [-M1], 1e-12, "b_m = -M_fb")
    # the tool (origin of frame 1) moves with z_s and d1 alike
    assert_rel(lin.tool_jacobian[2], [1.0], 1e-12, "tool Jacobian")
    assert_rel(lin.tool_input[2:], [1.0], 1e-12, "tool input")


def test_prismatic_frequencies_and_damping():
    result = modes(linearize(_prismatic(), [0.02]))
    omega_n = math.sqrt(K1 / M1)
    zeta = C1 / (2.0 * math.sqrt(K1 * M1))
    assert_rel(result.natural_frequencies_hz, [omega_n / (2 * math.pi)], what="f_n")
    assert_rel(
        result.damped_frequencies_hz,
        [omega_n * math.sqrt(1 - zeta**2) / (2 * math.pi)],
        what="f_d",
    )
    assert_rel(result.damping_ratios, [zeta], what="zeta")
    assert_rel(result.eigenvalues, [complex(-zeta * omega_n, omega_n * math.sqrt(1 - zeta**2))])
    assert_rel(np.abs(result.shapes), [[1 / math.sqrt(M1)]], what="mass-normalised shape")
    # the slider carries M1 of the M1 + 120 kg that move with the ground
    assert_rel(result.effective_mass_fraction, [M1 / (M1 + 120.0)], what="effective mass")


def test_damping_ratio_rule_on_the_slider():
    """c = 2 zeta sqrt(k M_ii): the given ratio comes back exactly."""
    result = modes(linearize(_prismatic(damping=None, damping_ratio=0.35), [0.0]))
    assert_rel(result.linear.C, [[2 * 0.35 * math.sqrt(K1 * M1)]], 1e-12, "C")
    assert_rel(result.damping_ratios, [0.35], what="zeta")


def test_overdamped_slider_gives_two_real_eigenvalues():
    """zeta = 2: lambda = omega_n (-zeta +- sqrt(zeta^2 - 1)), both real, ascending in |lambda|;
    reported as one mode with damped frequency 0 and zeta = 2."""
    result = modes(linearize(_prismatic(damping=None, damping_ratio=2.0), [0.0]))
    omega_n = math.sqrt(K1 / M1)
    expected = omega_n * np.array([-2.0 + math.sqrt(3.0), -2.0 - math.sqrt(3.0)])
    assert_rel(result.eigenvalues, expected + 0j, what="real eigenvalues")
    assert np.all(result.eigenvalues.imag == 0)
    # the two real roots are one overdamped mode: one entry, the equivalent zeta
    assert_rel(result.damping_ratios, [2.0], what="zeta of the overdamped mode")
    assert result.damped_frequencies_hz.tolist() == [0.0]


def test_prismatic_transmissibility():
    """Relative d1/z_s = m w^2 / (k - m w^2 + i w c); absolute ee_z/z_s = (k + i w c) / (...)."""
    lin = linearize(_prismatic(), [0.0])
    resp = frf(lin, ["d1", "ee_z", "z_s"], FREQ_HZ)
    w = 2 * np.pi * FREQ_HZ
    den = K1 - M1 * w**2 + 1j * w * C1
    assert_rel(resp.response[0], M1 * w**2 / den, what="relative transmissibility")
    assert_rel(resp.response[1], (K1 + 1j * w * C1) / den, what="absolute transmissibility")
    assert_rel(resp.response[2], np.ones_like(w), what="the input itself")
    assert resp.units == ("m/m", "m/m", "m/m")


# --------------------------------------------------------------------------- torsional pendulum

# A revolute row whose axis is horizontal: the mount rpy (pi/2, 0, 0) turns z_0 into -y of
# the ground frame and x_0, y_0 into x, z. The row has a = L, so frame 1 (and the point-ish
# mass at its origin) sits at distance L from the axis, at the angle phi = theta + q from
# the horizontal x axis in the vertical x-z plane:  r = (L cos phi, 0, h + z_s + L sin phi).
#   potential        V = m g (h + z_s + L sin phi)
#   gravity torque   g(phi) = dV/dphi = m g L cos phi
#   stiffness        K = k + dg/dphi = k - m g L sin phi
#   inertia          I = I_c + m L^2           (I_c: the small sphere about its centre)
#   coupling         M[theta, z_s] = m dz/dphi = m L cos phi
# so omega^2 = (k - m g L sin phi) / I: hanging (phi = -pi/2) stiffens, raised softens.

MP, LP, KP = 3.0, 0.4, 300.0  # kg, m, N m/rad
IC = 0.4 * MP * 0.02**2  # a 2 cm sphere about its centre [kg m^2]
IP = IC + MP * LP**2


def _pendulum(gravity=G, stiffness=KP, isolator=None, damping_ratio=0.08):
    link = make_link(
        "revolute",
        a=LP,
        mass=MP,
        com=(0.0, 0.0, 0.0),
        inertia=(IC, IC, IC),
        stiffness=stiffness,
        damping_ratio=damping_ratio,
    )
    return make_spec(
        [link],
        gravity=gravity,
        platform_mass=80.0,
        mount_rpy=(math.pi / 2, 0.0, 0.0),
        isolator=isolator,
    )


PHIS = [-math.pi / 2, -0.7, 0.0, 0.5, 1.2]


@pytest.mark.parametrize("phi", PHIS)
@pytest.mark.parametrize("gravity", [G, 0.0])
def test_pendulum_natural_frequency(phi, gravity):
    lin = linearize(_pendulum(gravity=gravity), [phi])
    stiff = KP - MP * gravity * LP * math.sin(phi)
    assert_rel(lin.K, [[stiff]], 1e-11, "K")
    assert_rel(lin.M, [[IP]], 1e-11, "M")
    result = modes(lin)
    assert_rel(result.omega, [math.sqrt(stiff / IP)], what="omega_n")
    # damped: I l^2 + c l + K = 0 with c = 2 zeta sqrt(k I) (the spring k, not K)
    c = 2 * 0.08 * math.sqrt(KP * IP)
    lam = complex(-c, math.sqrt(4 * IP * stiff - c * c)) / (2 * IP)
    assert_rel(result.eigenvalues, [lam], what="damped eigenvalue")


def test_pendulum_with_gravity_off_reproduces_the_paper_model():
    """--no-gravity (gravity=False) drops exactly the gravity stiffness -m g L sin(phi)."""
    spec = _pendulum()
    with_g = linearize(spec, [0.9])
    without = linearize(spec, [0.9], gravity=False)
    assert_rel(without.K, [[KP]], 1e-12, "K without gravity")
    assert_rel(with_g.K - without.K, [[-MP * G * LP * math.sin(0.9)]], 1e-10, "gravity term")


@pytest.mark.parametrize("phi", [-0.7, 0.3, 1.0])
def test_pendulum_transmissibility(phi):
    lin = linearize(_pendulum(), [phi])
    resp = frf(lin, ["theta1", "ee_z", "ee_x", "ee_y"], FREQ_HZ)
    w = 2 * np.pi * FREQ_HZ
    stiff = KP - MP * G * LP * math.sin(phi)
    c = 2 * 0.08 * math.sqrt(KP * IP)
    h_theta = MP * LP * math.cos(phi) * w**2 / (stiff - IP * w**2 + 1j * w * c)
    assert_rel(resp.response[0], h_theta, what="theta1 / z_s")
    # the mass at (L cos phi, 0, h + z_s + L sin phi): ee_z = z_s + L cos(phi) theta,
    # ee_x = -L sin(phi) theta, and nothing along y (the axis)
    assert_rel(resp.response[1], 1.0 + LP * math.cos(phi) * h_theta, what="ee_z / z_s")
    assert_rel(resp.response[2], -LP * math.sin(phi) * h_theta, what="ee_x / z_s")
    assert np.abs(resp.response[3]).max() <= 1e-12 * np.abs(resp.response[2]).max()


def test_raised_pendulum_beyond_its_spring_is_unstable():
    """Raised vertically (phi = pi/2) with k < m g L the gravity stiffness wins."""
    spec = _pendulum(stiffness=0.5 * MP * G * LP)
    lin = linearize(spec, [math.pi / 2])
    assert lin.K[0, 0] == pytest.approx(-0.5 * MP * G * LP, rel=1e-9)
    with pytest.raises(UnstableError, match="statically unstable"):
        modes(lin)


# --------------------------------------------------------------------------- static sag


@pytest.mark.parametrize("phi", [-0.7, 0.0, 0.5, 1.2])
def test_pendulum_static_sag(phi):
    """The spring deflects by dq = -g/k = -m g L cos(phi)/k; the tool by J dq with
    J = (-L sin phi, 0, L cos phi)."""
    result = modes(linearize(_pendulum(), [phi]))
    dq = -MP * G * LP * math.cos(phi) / KP
    expected = np.array([-LP * math.sin(phi) * dq, 0.0, LP * math.cos(phi) * dq])
    sag = result.static_sag()
    assert np.abs(sag - expected).max() <= REL * np.abs(expected).max()
    assert (
        np.abs(result.static_sag(joints_only=True) - expected).max() <= REL * np.abs(expected).max()
    )


def test_pendulum_static_sag_on_the_isolator():
    """On the isolator the platform also sinks by (m_p + m) g / k_iso."""
    k_iso = 8.0e4
    iso = dict(unsprung_mass=20.0, stiffness=k_iso, damping_ratio=0.2)
    phi = 0.4
    result = modes(linearize(_pendulum(isolator=iso), [phi]))
    assert result.linear.free_names == ("z_s", "theta1")
    dq = -MP * G * LP * math.cos(phi) / KP
    joint = np.array([-LP * math.sin(phi) * dq, 0.0, LP * math.cos(phi) * dq])
    sink = np.array([0.0, 0.0, -(80.0 + MP) * G / k_iso])
    scale = np.abs(joint + sink).max()
    assert np.abs(result.static_sag(joints_only=False) - (joint + sink)).max() <= REL * scale
    assert np.abs(result.static_sag() - joint).max() <= REL * scale


def test_slider_static_sag():
    """A vertical slider sinks by m g / k; without gravity nothing sags."""
    result = modes(linearize(_prismatic(), [0.0]))
    assert_rel(result.static_sag()[2:], [-M1 * G / K1], what="sag")
    assert np.abs(result.static_sag()[:2]).max() <= 1e-12 * M1 * G / K1
    assert np.all(modes(linearize(_prismatic(gravity=0.0), [0.0])).static_sag() == 0.0)


# --------------------------------------------------------------------------- quarter car

MU, MPLAT, MA = 35.0, 220.0, 4.0  # unsprung, platform, arm [kg]
KS, KT, CT, ZETA_S = 1.2e5, 9.0e5, 150.0, 0.25  # isolator, tyre [N/m, N s/m], isolator zeta
IZ, KA = 0.02, 2.0e4  # arm inertia about its vertical axis [kg m^2], arm stiffness [N m/rad]
MS = MPLAT + MA  # sprung mass
CS = 2 * ZETA_S * math.sqrt(KS * MS)  # the damping rule with M[z_s, z_s] = MS


def _quarter_car():
    # the arm: one revolute row about the vertical z_0 with its CoM on the axis, so that it
    # adds its mass to the sprung mass and its own mode (omega^2 = k / I_zz) is decoupled
    arm = make_link(
        "revolute",
        d=0.3,
        mass=MA,
        com=(0.0, 0.0, 0.05),
        inertia=(0.03, 0.03, IZ),
        stiffness=KA,
        damping=1.0,
    )
    iso = dict(
        unsprung_mass=MU,
        stiffness=KS,
        damping_ratio=ZETA_S,
        tyre_stiffness=KT,
        tyre_damping=CT,
    )
    return make_spec([arm], platform_mass=MPLAT, isolator=iso)


def test_quarter_car_natural_frequencies():
    """det(K - w^2 M) = m_u m_s w^4 - (k_t m_s + k_s (m_u + m_s)) w^2 + k_t k_s = 0."""
    lin = linearize(_quarter_car(), [0.4])
    assert lin.input_name == "z_g"
    assert lin.free_names == ("z_u", "z_s", "theta1")
    b = KT * MS + KS * (MU + MS)
    disc = math.sqrt(b * b - 4 * MU * MS * KT * KS)
    w2 = sorted([(b - disc) / (2 * MU * MS), (b + disc) / (2 * MU * MS), KA / IZ])
    result = modes(lin)
    assert_rel(result.omega, np.sqrt(w2), what="omega_n")
    assert_rel(lin.C[1, 1], CS, 1e-12, "isolator damping by the ratio rule")


def test_quarter_car_damped_eigenvalues():
    """Roots of det(l^2 M + l C + K) in absolute coordinates x_u, x_s (a quartic)."""
    result = modes(linearize(_quarter_car(), [0.4]))
    p = np.polynomial.polynomial
    a11 = [KS + KT, CS + CT, MU]
    a22 = [KS, CS, MS]
    a12 = [-KS, -CS]
    quartic = p.polysub(p.polymul(a11, a22), p.polymul(a12, a12))
    roots = p.polyroots(quartic)
    roots = roots[roots.imag > 0]
    arm = np.roots([IZ, 1.0, KA])
    arm = arm[arm.imag > 0]
    expected = np.concatenate([roots, arm])
    expected = expected[np.argsort(expected.imag)]
    assert_rel(result.eigenvalues, expected, what="damped eigenvalues")


def test_quarter_car_transmissibility():
    """Cramer's rule on the 2x2 dynamic stiffness in absolute coordinates."""
    lin = linearize(_quarter_car(), [0.4])
    resp = frf(lin, ["ee_z", "z_u", "z_s", "theta1", "z_g"], FREQ_HZ)
    w = 2 * np.pi * FREQ_HZ
    jw = 1j * w
    ks, kt = KS + jw * CS, KT + jw * CT
    d11 = ks + kt - MU * w**2
    d22 = ks - MS * w**2
    den = d11 * d22 - ks * ks
    x_s = kt * ks / den
    x_u = kt * d22 / den
    assert_rel(resp.response[0], x_s, what="sprung (tool) / ground")
    assert_rel(resp.response[1], x_u, what="unsprung / ground")
    assert_rel(resp.response[2], x_s - x_u, what="isolator stroke / ground")
    # the arm joint does not feel vertical motion (its CoM is on its vertical axis)
    assert np.abs(resp.response[3]).max() < 1e-12
    assert_rel(resp.response[4], np.ones_like(w), what="the input itself")
