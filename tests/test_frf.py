"""Frequency responses: against python-control on the exported state space, internal
consistency (grid, phase, CSV), and the coupling of the built-in model's joints."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

from platvib.analysis.frf import frequency_grid, frf, response_matrix
from platvib.analysis.linear import linearize
from platvib.errors import ArgumentError, OutputError
from platvib.model.spec import load_model

#: The issue's tolerance against python-control (element-wise relative, complex).
REL = 1e-9
FREQ_HZ = np.geomspace(0.1, 300.0, 600)


@pytest.fixture(scope="module")
def paper():
    return load_model("paper")


def _variants(paper):
    tyre = paper.with_isolator(tyre_stiffness=1.0e6, tyre_damping=500.0)
    return {
        "rigid": (linearize(paper, rigid=True), ["ee_z", "theta6", "theta2", "ee_x", "ee_y"]),
        "isolated": (linearize(paper), ["ee_z", "z_s", "theta6", "theta1", "z_u"]),
        "tyre": (linearize(tyre, config="folded"), ["ee_z", "z_u", "z_s", "theta3", "z_g"]),
        "rigid_no_gravity": (linearize(paper, gravity=False, rigid=True), ["theta4", "ee_z"]),
    }


@pytest.mark.parametrize("variant", ["rigid", "isolated", "tyre", "rigid_no_gravity"])
def test_frf_equals_python_control(paper, variant):
    """Our batched solve against python-control's evaluation of ``to_control()``, to 1e-9.

    python-control evaluates ``y = C x + D u`` with ``x = (sI - A)^-1 B u``: its round-off
    is relative to ``|C| |x| + |D|`` (normwise over the displacement states, the only ones
    C reads), not to ``|y|``. A joint output can be far smaller than the states it is
    computed from (at 0.1 Hz theta6 of the rigid model is the sum of a w^2-small strictly
    proper part and ``D``; in the isolated model it is 1e-12 of the platform state): there
    python-control's relative error reaches 3e-4, while ours is exact to 1e-15
    (test_frf_equals_exact_rational_arithmetic). So the error is measured against that
    scale everywhere, and plainly relative to ``|y|`` wherever ``|y|`` is at least 1% of
    it (the bulk of the points for ee_z, z_s, z_u).
    """
    import control

    lin, outputs = _variants(paper)[variant]
    ours = frf(lin, outputs, FREQ_HZ)
    sys = lin.to_control(outputs)
    theirs = control.frequency_response(sys, 2 * np.pi * FREQ_HZ)
    ref = np.asarray(theirs.complex).reshape(len(outputs), FREQ_HZ.size)
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    n = lin.n
    assert np.all(c[:, n:] == 0)  # outputs read displacement states only
    jw = 2j * np.pi * FREQ_HZ[:, None, None]
    states = np.linalg.solve(jw * np.eye(2 * n) - a, np.broadcast_to(b, (FREQ_HZ.size, 2 * n, 1)))
    state_norm = np.linalg.norm(states[:, :n, 0], axis=1)  # per frequency
    scale = np.linalg.norm(c, axis=1)[:, None] * state_norm[None, :] + np.abs(d)
    err = np.abs(ours.response - ref)
    worst = (err / scale).max(axis=1)
    assert np.all(worst <= REL), dict(zip(outputs, worst))
    plain = np.abs(ref) >= 0.01 * scale
    assert np.all(err[plain] <= REL * np.abs(ref[plain]))
    assert ours.input_name == sys.input_labels[0]


class _Complex:
    """Exact complex rationals (pairs of Fractions), for a reference solve."""

    __slots__ = ("re", "im")

    def __init__(self, re, im=Fraction(0)):
        self.re, self.im = re, im

    def __add__(self, o):
        return _Complex(self.re + o.re, self.im + o.im)

    def __sub__(self, o):
        return _Complex(self.re - o.re, self.im - o.im)

    def __mul__(self, o):
        return _Complex(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    def __truediv__(self, o):
        den = o.re * o.re + o.im * o.im
        return _Complex(
            (self.re * o.re + self.im * o.im) / den, (self.im * o.re - self.re * o.im) / den
        )


def _exact_response(lin, rows, direct, w):
    """y = E (K - w^2 M + i w C)^-1 (b_k + i w b_c - w^2 b_m) + e in exact arithmetic
    (the float inputs taken as the rationals they are; Gaussian elimination)."""
    n = lin.n
    w = Fraction(w)
    F = Fraction
    a = [
        [_Complex(F(lin.K[i, j]) - w * w * F(lin.M[i, j]), w * F(lin.C[i, j])) for j in range(n)]
        for i in range(n)
    ]
    b = [_Complex(F(lin.b_k[i]) - w * w * F(lin.b_m[i]), w * F(lin.b_c[i])) for i in range(n)]
    for c in range(n):
        p = next(r for r in range(c, n) if a[r][c].re != 0 or a[r][c].im != 0)
        a[c], a[p], b[c], b[p] = a[p], a[c], b[p], b[c]
        for r in range(c + 1, n):
            f = a[r][c] / a[c][c]
            for k in range(c, n):
                a[r][k] = a[r][k] - f * a[c][k]
            b[r] = b[r] - f * b[c]
    x = [None] * n
    for c in reversed(range(n)):
        s = b[c]
        for k in range(c + 1, n):
            s = s - a[c][k] * x[k]
        x[c] = s / a[c][c]
    out = []
    for r in range(rows.shape[0]):
        s = _Complex(F(direct[r]))
        for i in range(n):
            s = s + _Complex(F(rows[r, i])) * x[i]
        out.append(complex(float(s.re), float(s.im)))
    return np.array(out)


@pytest.mark.parametrize("variant", ["rigid", "isolated", "tyre"])
def test_frf_equals_exact_rational_arithmetic(paper, variant):
    """Element-wise relative 1e-12 against an exact solve, low frequencies included."""
    lin, outputs = _variants(paper)[variant]
    freq = np.array([0.1, 1.0, 3.7, 30.0, 300.0])
    ours = frf(lin, outputs, freq).response
    rows, direct = lin.output_map(outputs)
    for k, f in enumerate(freq):
        exact = _exact_response(lin, rows, direct, 2 * np.pi * f)
        err = np.abs(ours[:, k] - exact) / np.abs(exact)
        assert np.all(err <= 1e-12), (f, dict(zip(outputs, err)))


def test_response_matrix_solves_the_dynamic_stiffness(paper):
    """(K - w^2 M + i w C) x = b_k + i w b_c - w^2 b_m at every frequency."""
    lin = linearize(paper)
    omega = 2 * np.pi * FREQ_HZ[::37]
    x = response_matrix(lin, omega)
    for k, w in enumerate(omega):
        dyn = lin.K - w * w * lin.M + 1j * w * lin.C
        rhs = lin.b_k + 1j * w * lin.b_c - w * w * lin.b_m
        res = np.linalg.norm(dyn @ x[:, k] - rhs) / (
            np.linalg.norm(dyn, 2) * np.linalg.norm(x[:, k])
        )
        assert res < 1e-13


def test_static_limit_is_rigid_body_motion(paper):
    """At very low frequency everything follows the ground: ee_z -> 1, joints -> 0."""
    for lin in (linearize(paper), linearize(paper, rigid=True)):
        resp = frf(lin, ["ee_z", "theta2"], np.array([1e-4]))
        assert abs(resp.response[0, 0] - 1.0) < 1e-6
        assert abs(resp.response[1, 0]) < 1e-6


def test_grid_phase_and_exports(paper, tmp_path):
    grid = frequency_grid(1.0, 100.0, 100)
    assert grid[0] == 1.0 and grid[-1] == 100.0 and np.allclose(np.diff(grid), 1.0)
    log = frequency_grid(1.0, 100.0, 3, log=True)
    np.testing.assert_allclose(log, [1.0, 10.0, 100.0], rtol=1e-14)
    for bad in [(0.0, 10.0, 10), (10.0, 1.0, 10), (1.0, 10.0, 1), (1.0, float("inf"), 10)]:
        with pytest.raises(ArgumentError):
            frequency_grid(*bad)
    lin = linearize(paper, rigid=True)
    resp = frf(lin, ["theta6", "ee_z"], frequency_grid(1.0, 100.0, 1000))
    phase = resp.phase_deg("theta6")
    assert np.abs(np.diff(phase)).max() < 180.0  # unwrapped
    np.testing.assert_allclose(
        np.exp(1j * np.radians(phase)) * resp.magnitude("theta6"), resp.response[0], rtol=1e-12
    )
    np.testing.assert_allclose(
        resp.magnitude_db(1), 20 * np.log10(np.abs(resp.response[1])), rtol=1e-13
    )
    doc = resp.to_dict("ee_z")
    assert set(doc) == {
        "input",
        "output",
        "units",
        "frequency_hz",
        "magnitude",
        "phase_deg",
        "real",
        "imag",
    }
    assert doc["units"] == "m/m" and resp.units[0] == "rad/m"
    json.dumps(doc, allow_nan=False)
    path = tmp_path / "ee_z.csv"
    resp.write_csv(path, "ee_z")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 4] + 1j * table[:, 5], resp.response[1], rtol=1e-11)
    with pytest.raises(OutputError, match="valid"):
        frf(lin, "nonsense")


# --------------------------------------------------------------------------- coupling


@pytest.mark.parametrize("rigid", [True, False])
def test_default_configuration_couples_every_joint(paper, rigid):
    """Every joint of the built-in model responds to the ground at its default pose.

    Peaks over 1-100 Hz are 9e-3 rad/m (rigid) and 1.4e-4 rad/m (isolated) for theta6,
    the weakest; round-off would give ~1e-15. The thresholds keep a factor > 10.
    """
    lin = linearize(paper, config="default", rigid=rigid)
    resp = frf(lin, list(paper.joint_names), frequency_grid(1.0, 100.0, 400))
    peaks = np.abs(resp.response).max(axis=1)
    floor = 1e-4 if rigid else 1e-5
    weak = {n: p for n, p in zip(paper.joint_names, peaks) if p < floor}
    assert not weak, f"joints barely coupled to vertical motion: {weak}"


def test_theta6_has_no_direct_coupling_in_the_paper_model(paper):
    """``M[z_s, theta6] = 0`` at every pose: the flange's CoM lies on its own axis, so the
    base acceleration never acts on theta6 directly (at the home pose as at the default
    one); theta6 responds only through its inertial coupling with the other joints."""
    for config in ("home", "default", "folded"):
        lin = linearize(paper, config=config, rigid=True)
        b = dict(zip(lin.free_names, lin.b_m))
        assert abs(b["theta6"]) <= 1e-12 * np.abs(lin.b_m).max(), config
        assert abs(b["theta2"]) > 0.1 * np.abs(lin.b_m).max(), config


@pytest.mark.parametrize("rigid", [True, False])
def test_turned_wrist_decouples_theta6(paper, rigid):
    """The design's known hazard: at the home pose with theta5 = pi/2 the flange axis is
    horizontal and perpendicular to the shoulder axes, so theta6 has no inertial or gravity
    coupling left (its column of M and K is diagonal) and its response is zero to
    round-off, while the other joints respond as usual."""
    q = [0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0]
    assert paper.configuration("wrist_turned") == tuple(q)
    lin = linearize(paper, q, rigid=rigid)
    resp = frf(lin, ["theta6", "theta2"], frequency_grid(1.0, 100.0, 400))
    peaks = np.abs(resp.response).max(axis=1)
    assert peaks[1] > 1.0  # rad/m
    assert peaks[0] <= 1e-12 * peaks[1]
    col = list(lin.free_names).index("theta6")
    assert np.delete(np.abs(lin.M[:, col]), col).max() <= 1e-12 * lin.M[col, col]
    assert np.delete(np.abs(lin.K[:, col]), col).max() <= 1e-12 * lin.K[col, col]


def test_refined_peak_beats_the_coarse_grid_and_matches_a_fine_one():
    """The paper's 1 Hz grid misses the isolator peak of ee_z; refine_peak finds the value a
    10^5-point grid finds (to its resolution), never below the coarse grid's."""
    from platvib.analysis.frf import refine_peak
    from platvib.model.spec import load_model

    lin = linearize(load_model("paper"))
    coarse = frequency_grid(1.0, 100.0, 100)
    grid_mag = frf(lin, "ee_z", coarse).magnitude().max()  # the coarse grid's largest sample
    mag, at_hz = refine_peak(lin, "ee_z", coarse)
    fine = frequency_grid(3.0, 5.0, 100001)
    fine_resp = frf(lin, "ee_z", fine)
    fine_mag = fine_resp.magnitude().max()  # the fine grid's samples (peak() is refined now)
    fine_hz = fine[np.argmax(fine_resp.magnitude())]
    assert mag >= grid_mag * (1 + 1e-3)
    assert abs(mag - fine_mag) <= 1e-9 * fine_mag
    assert abs(at_hz - fine_hz) <= 2 * (fine[1] - fine[0])


@pytest.mark.parametrize("rigid", [True, False])
def test_drawn_bode_maximum_is_the_true_peak(paper, rigid):
    """The drawn curve's maximum is within 1 % of the true peak (it was 2 dB below it)."""
    import matplotlib.pyplot as plt

    from platvib.plot import bode

    lin = linearize(paper.rigid() if rigid else paper)
    resp = frf(lin, ("theta6", "ee_z"), frequency_grid())
    true = resp.peak("ee_z")[0]
    fig = bode([resp], output="ee_z", title="t")
    ax = fig.axes[0]
    drawn = 10 ** (np.max(ax.lines[0].get_ydata()) / 20)
    assert abs(drawn / true - 1) < 0.01
    # the natural frequencies inside the band are marked, the pose is in the title
    in_band = [f for f in resp.natural_frequencies_hz if 1.0 <= f <= 100.0]
    marks = [ln for ln in ax.lines if ln.get_linestyle() == ":"]
    assert len(marks) == len(in_band) >= 1
    assert "default pose" in ax.get_title()
    plt.close(fig)
    # the defect: the same curve through the 100 grid samples only reads low
    fig = bode([resp], output="ee_z", dense=False)
    sampled = 10 ** (np.max(fig.axes[0].lines[0].get_ydata()) / 20)
    assert sampled < true * 0.99
    plt.close(fig)


@pytest.mark.slow
def test_frf_power_transmissibility_plot_is_written(tmp_path, capsys):
    from platvib.cli.main import main

    path = tmp_path / "p.png"
    assert main(["frf", "--speed", "2", "--track-coherence", "0.5", "--plot", str(path)]) == 0
    assert path.exists() and path.stat().st_size > 1000
    out = capsys.readouterr().out
    assert "power transmissibility: peak" in out
