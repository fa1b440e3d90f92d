"""Rocking platform: heave, pitch and roll on isolator mounts, input per wheel.

Closed-form cases first (half car, four symmetric mounts, two-body pitch on tyres, static
sag), then the heave model against the core's numbers, then internal consistency (wheel
inputs add up, travelling profile, cross-spectra), the mass matrix against an independent
numpy implementation, validation and the command line.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from platvib.analysis.frf import frf, frf_input, frf_wheels
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.analysis.responses import (
    power_transmissibility,
    response_psd,
    rms_response,
    track_responses,
)
from platvib.errors import ArgumentError, SpecError
from platvib.model.multibody import build
from platvib.model.platform import mount_matrices, rocking
from platvib.model.spec import BUILTIN_DIR, load_model, parse_model
from platvib.model.urdf import generate_urdf

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TWO_PI = 2.0 * math.pi
PAPER = tomllib.loads((BUILTIN_DIR / "paper.toml").read_text())

# A negligible arm: one tiny link at the platform CoM (its modes are far above the platform's).
TINY_LINK = {
    "name": "theta1",
    "mass": 1e-12,
    "com": [0.0, 0.0, 0.0],
    "inertia": [1e-14, 1e-14, 1e-14],
    "stiffness": 1.0,
    "damping": 0.0,
}
M_P, IXX, IYY, IZZ = 200.0, 15.0, 30.0, 40.0


def box_model(
    mounts, wheels, *, tyre=None, gravity=0.0, height=0.2, motion="heave-pitch-roll", mount_z=-0.1
):
    """A platform with a negligible arm on the given mounts ((x, y, k) or (x, y, k, zeta))."""
    iso = {"unsprung_mass": 30.0, "unsprung_inertia": [2.0, 3.0, 4.0], "mounts": []}
    for m in mounts:
        x, y, k = m[:3]
        entry = {"xyz": [x, y, mount_z], "stiffness": k}
        if len(m) > 3:
            entry["damping_ratio"] = m[3]
        else:
            entry["damping"] = 0.0
        iso["mounts"].append(entry)
    if tyre is not None:
        iso["tyre_stiffness"] = tyre
    doc = {
        "name": "box",
        "gravity": gravity,
        "platform": {
            "mass": M_P,
            "inertia": [IXX, IYY, IZZ],
            "height": height,
            "motion": motion,
            "wheels": [{"xyz": [x, y, -0.2]} for x, y in wheels],
        },
        "isolator": iso,
        "links": [dict(TINY_LINK)],
    }
    return parse_model(doc, source="box.toml")


def paper_doc(**platform):
    doc = copy.deepcopy(PAPER)
    doc["platform"].update(platform)
    return doc


def rocking_paper(a=0.4, b=0.3, tyre=None):
    """The built-in model on four wheels at (+-a, +-b) with a mount above each."""
    spec = load_model("paper")
    corners = [(sx * a, sy * b, -0.15) for sx in (1, -1) for sy in (1, -1)]
    spec = rocking(spec, corners)
    if tyre is not None:
        spec = spec.with_isolator(tyre_stiffness=tyre)
    return spec


def sorted_platform_hz(spec, count=3):
    return np.sort(modes(linearize(spec)).natural_frequencies_hz)[:count]


# --------------------------------------------------------------------------- closed form


@pytest.mark.parametrize("k1, k2, a, b", [(4e4, 6e4, 0.5, 0.3), (3e4, 3e4, 0.4, 0.4)])
def test_half_car_bounce_and_pitch(k1, k2, a, b):
    """Mounts at x = +a (k1) and x = -b (k2), each split over y = +-w (to carry roll)."""
    w = 0.35
    mounts = [(a, w, k1 / 2), (a, -w, k1 / 2), (-b, w, k2 / 2), (-b, -w, k2 / 2)]
    spec = box_model(mounts, [(a, w), (a, -w), (-b, w), (-b, -w)])
    k_zz, k_zp, k_pp = k1 + k2, -(k1 * a - k2 * b), k1 * a * a + k2 * b * b
    # det([[k_zz - m w2, k_zp], [k_zp, k_pp - I w2]]) = 0
    p, q = k_zz / M_P + k_pp / IYY, (k_zz * k_pp - k_zp**2) / (M_P * IYY)
    disc = math.sqrt(p * p / 4 - q)
    bounce_pitch = [math.sqrt(p / 2 - disc), math.sqrt(p / 2 + disc)]
    roll = math.sqrt(k_zz * w * w / IXX)
    expected = np.sort(np.array(bounce_pitch + [roll]) / TWO_PI)
    np.testing.assert_allclose(sorted_platform_hz(spec), expected, rtol=1e-9)
    lin = linearize(spec)
    coupling = lin.K[lin.free_names.index("z_s"), lin.free_names.index("pitch_s")]
    if k1 * a == k2 * b:  # symmetric: bounce and pitch decouple
        assert coupling == 0.0
        decoupled = np.sort(np.array([math.sqrt(k_zz / M_P), math.sqrt(k_pp / IYY), roll]))
        np.testing.assert_allclose(sorted_platform_hz(spec), decoupled / TWO_PI, rtol=1e-9)
    else:
        assert coupling == pytest.approx(k_zp, rel=1e-12)
        assert abs(coupling) > 1e3


def test_four_symmetric_mounts():
    a, b, k = 0.45, 0.3, 2.5e4
    corners = [(sx * a, sy * b) for sx in (1, -1) for sy in (1, -1)]
    spec = box_model([(x, y, k) for x, y in corners], corners)
    md = modes(linearize(spec))
    expected = {
        "z_s": math.sqrt(4 * k / M_P) / TWO_PI,
        "pitch_s": math.sqrt(4 * k * a * a / IYY) / TWO_PI,
        "roll_s": math.sqrt(4 * k * b * b / IXX) / TWO_PI,
    }
    summary = md.summary()
    got = dict(zip(summary["dominant_dof"], summary["natural_frequencies_hz"]))
    for dof, f_hz in expected.items():
        assert got[dof] == pytest.approx(f_hz, rel=1e-9)
    # rocking modes named by their dominant DOF, in ascending frequency
    order = sorted(expected, key=expected.get)
    assert summary["dominant_dof"][:3] == order


def test_pitch_on_tyres_two_body_closed_form():
    """Unsprung body on tyres, sprung body on mounts, both CoMs at one point (height 0)."""
    a, b, k, k_t = 0.5, 0.3, 2e4, 4e5
    corners = [(sx * a, sy * b) for sx in (1, -1) for sy in (1, -1)]
    spec = box_model([(x, y, k) for x, y in corners], corners, tyre=k_t, height=0.0)
    k_m, k_g = 4 * k * a * a, 4 * (k_t / 4) * a * a  # pitch stiffness of mounts and tyres
    i_s, i_u = IYY, 3.0
    # absolute pitch angles: I_s th_s'' + k_m (th_s - th_u) = 0, I_u th_u'' + ... + k_g th_u = 0
    p = k_m / i_s + (k_m + k_g) / i_u
    q = k_m * k_g / (i_s * i_u)
    roots = np.sqrt([p / 2 - math.sqrt(p * p / 4 - q), p / 2 + math.sqrt(p * p / 4 - q)])
    md = modes(linearize(spec))
    summary = md.summary()
    pitch_hz = [
        f
        for f, d in zip(summary["natural_frequencies_hz"], summary["dominant_dof"])
        if "pitch" in d
    ]
    np.testing.assert_allclose(sorted(pitch_hz), roots / TWO_PI, rtol=1e-9)


def test_static_sag_on_mounts():
    """Sprung weight W on four mounts: the CoM (and the tool at it) sags by W (K^-1)_zz.

    With sum k x = sum k y = 0 the mounts do not pitch or roll the platform and the
    sag is W / sum k straight down; otherwise K = sum k [1, -x, y]^T [1, -x, y], by hand.
    """
    pts = [(0.5, 0.3), (0.5, -0.3), (-0.4, 0.3), (-0.4, -0.3)]
    weight = M_P * 9.81
    for k in ([2e4, 2e4, 2.5e4, 2.5e4], [2e4, 3e4, 2.5e4, 4e4]):
        spec = box_model([(x, y, kk) for (x, y), kk in zip(pts, k)], pts, gravity=9.81)
        sag = modes(linearize(spec)).static_sag(joints_only=False)
        k_hand = sum(kk * np.outer([1, -x, y], [1, -x, y]) for (x, y), kk in zip(pts, k))
        assert sag[2] == pytest.approx(-weight * np.linalg.inv(k_hand)[0, 0], rel=1e-9)
        if k[0] == k[1]:
            assert sag[2] == pytest.approx(-weight / sum(k), rel=1e-9)
            assert abs(sag[0]) < 1e-12 and abs(sag[1]) < 1e-12


def test_mount_damping_rule():
    """Equal damping ratios: C = 2 zeta sqrt(M[z_s,z_s] / sum k) K on the platform block."""
    zeta = 0.15
    corners = [(0.5, 0.3), (0.5, -0.3), (-0.4, 0.3), (-0.4, -0.3)]
    spec = box_model([(x, y, 2e4 + 1e4 * i, zeta) for i, (x, y) in enumerate(corners)], corners)
    lin = linearize(spec)
    idx = [lin.free_names.index(n) for n in ("z_s", "pitch_s", "roll_s")]
    k3, c3 = lin.K_spring[np.ix_(idx, idx)], lin.C[np.ix_(idx, idx)]
    m_zz = lin.M_full[lin.dof_names.index("z_s"), lin.dof_names.index("z_s")]
    factor = 2 * zeta * math.sqrt(m_zz / spec.isolator.stiffness)
    np.testing.assert_allclose(c3, factor * k3, rtol=1e-12, atol=1e-9)
    # heave damping equals the one-mount rule 2 zeta sqrt(sum k M_zz)
    assert c3[0, 0] == pytest.approx(2 * zeta * math.sqrt(spec.isolator.stiffness * m_zz))
    k_direct, _ = mount_matrices(spec.isolator, m_zz)
    np.testing.assert_array_equal(k_direct, k3)


# --------------------------------------------------------------------------- heave = core

# SNAPSHOT, not a truth: numbers the code itself computed (commit 707216c, before the rocking
# platform came) for the built-in model. test_heave_equals_core detects a CHANGE of the heave
# model since then (a regression guard while the platform code grew), never an error: a wrong
# model at 707216c would pass it. What the heave model is checked against instead: closed
# forms in tests/test_closed_form.py (slider, pendulum, quarter car), the mass matrix
# against numpy in test_mass_matrix_against_numpy, and in this file the half car's bounce and
# pitch (test_half_car_bounce_and_pitch). When a deliberate change moves these numbers,
# recompute them and say why in the commit.
SNAPSHOT_707216C = {
    "isolated": {
        "K_sum": 207490.5288817822, "C_sum": 2611.9899821553263, "M_norm": 267.1351186055176,
        "b_m": [-267.0489, 0.0, 3.7519441878798228, 1.6502924875831084, 0.08762359292596517,
                -0.006211472309202352, 0.0],
        "urdf_sha256": "d1ff87740a755695280b7b8e15077fff36e2374951351de29db6459ca4bd68ba",
        "fn": [3.764074151830154, 9.383823941202193, 11.494334554452331, 28.682266780964955,
               154.22243197933815, 273.8995771958051, 1200.4547980932107],
        "zeta": [0.19882079099145258, 0.08954303822697866, 0.10057224353855053,
                 0.16667633681952373, 0.14332592019559529, 0.10866617792294181,
                 0.10014697431638024],
        "re": [0.002469479969526731, 0.036282063228590206, 0.11566286491510273,
               0.00015771867649266782, 1.0897341179537319, 1.4382920466357068,
               -0.06526337341103772, 0.0003828632836720969, -0.016136347703520557,
               -0.23911521916940529, -0.060796975368343886, -0.0035738220018620183],
        "im": [-7.906120194897658e-05, -0.09730596305154615, 0.020863674716675048,
               0.001983898394530745, -0.008905555989656424, -3.009673906308169,
               0.38888073625757386, 0.009835766678695207, 0.0004545822063578654,
               0.6105838616734948, -0.5902487467419218, -0.034402269578887194],
    },
    "rigid": {
        "K_sum": 57490.5288817822, "C_sum": 80.35541136909254, "M_norm": 3.527047951765452,
        "b_m": [0.0, 3.7519441878798228, 1.6502924875831084, 0.08762359292596517,
                -0.006211472309202352, 0.0],
        "urdf_sha256": "af4727fda3abf04ee0db26467eeaaa22b1ba490fce6524b7cc767424bfb3eb4c",
        "fn": [9.269992815992092, 11.482858921230939, 28.680844955336745, 154.2195048943786,
               273.89899459344093, 1200.4546721866468],
        "zeta": [0.08654517728916178, 0.10034013709695937, 0.16672106236537904,
                 0.14332145845526034, 0.10866616998392989, 0.10014696763809419],
        "re": [0.0022983838172592292, 0.03790084550109711, -0.3961014570884779,
               -0.0694386424319725, 1.0140411098678062, 1.2237746885180067,
               -1.6855874732303415, -0.3423032757868647, -0.015017895092487531,
               -0.23968899212882902, 2.96845253588486, 1.2082363897275241],
        "im": [-5.535834653191907e-05, -0.003926723029362423, 0.4976095444536847,
               -0.004282201894068973, -0.000252261907577502, -0.017539950960962693,
               -1.3084956450019614, -0.03504254645987975, 0.0003040126209349735,
               0.020875759678046835, 1.2243549854594489, 0.04522286039115264],
    },
}  # fmt: skip


@pytest.mark.parametrize("variant", ["isolated", "rigid"])
def test_heave_equals_core(variant):
    """motion = "heave" (explicit or default): URDF byte for byte, modes and FRFs as the core
    computed them (a SNAPSHOT: see :data:`SNAPSHOT_707216C`; it detects change, not error).

    The linear model's matrices are compared to 1e-13 relative, frequency responses (a
    well-conditioned solve) to 1e-10 and natural frequencies to 1e-10: not bit for bit,
    since another BLAS, or another eigensolver of modes.py, rounds differently (the lowest
    eigenvalue carries eps times the spread lambda_max / lambda_min ~ 1e4 of the problem).
    In-process the explicit and the default heave model are bit-identical.
    """
    implicit = load_model("paper")
    explicit = parse_model(paper_doc(motion="heave"), source="paper")
    if variant == "rigid":
        implicit, explicit = implicit.rigid(), explicit.rigid()
    ref = SNAPSHOT_707216C[variant]
    for spec in (implicit, explicit):
        urdf = generate_urdf(spec).encode()
        assert hashlib.sha256(urdf).hexdigest() == ref["urdf_sha256"]
    lin_i, lin_e = linearize(implicit), linearize(explicit)
    assert lin_e.K.sum() == pytest.approx(ref["K_sum"], rel=1e-13)
    assert lin_e.C.sum() == pytest.approx(ref["C_sum"], rel=1e-13)
    assert np.linalg.norm(lin_e.M) == pytest.approx(ref["M_norm"], rel=1e-13)
    np.testing.assert_allclose(lin_e.b_m, ref["b_m"], rtol=1e-13, atol=1e-15)
    md = modes(lin_e)
    np.testing.assert_allclose(md.natural_frequencies_hz, ref["fn"], rtol=1e-10)
    np.testing.assert_allclose(md.damping_ratios, ref["zeta"], rtol=1e-10)
    resp = frf(lin_e, ["ee_x", "ee_z", "theta2"], [1.0, 3.7, 12.0, 55.0]).response
    np.testing.assert_allclose(resp.real.ravel(), ref["re"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(resp.imag.ravel(), ref["im"], rtol=1e-10, atol=1e-14)
    for key in ("M", "C", "K", "b_m", "b_c", "b_k", "tool_input", "tool_jacobian"):
        np.testing.assert_array_equal(getattr(lin_i, key), getattr(lin_e, key))
    assert lin_e.B_m is None and lin_e.prescribed_names == ()


def test_heave_with_mounts_equals_shorthand():
    """Four mounts sharing the isolator under motion = "heave" give exactly the one-mount model."""
    doc = paper_doc()
    iso = doc["isolator"]
    k, zeta = iso.pop("stiffness"), iso.pop("damping_ratio")
    iso["mounts"] = [
        {"xyz": [sx * 0.4, sy * 0.3, -0.15], "stiffness": k / 4, "damping_ratio": zeta}
        for sx in (1, -1)
        for sy in (1, -1)
    ]
    mounted = parse_model(doc, source="m.toml")
    core = load_model("paper")
    assert mounted.isolator.stiffness == core.isolator.stiffness
    assert generate_urdf(mounted) == generate_urdf(core)
    a, b = linearize(mounted), linearize(core)
    for key in ("M", "C", "K", "b_m", "b_c", "b_k"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


# --------------------------------------------------------------------------- wheel inputs

FREQ = np.array([0.7, 2.0, 3.9, 5.1, 9.0, 14.0, 40.0])
OUTS = ["ee_x", "ee_y", "ee_z", "z_s", "pitch_s", "roll_s", "theta2"]


@pytest.mark.parametrize("variant", ["isolated", "rigid", "tyre", "heave"])
def test_wheel_inputs_add_up(variant):
    if variant == "heave":  # the paper's model on four wheels: each carries 1/4 of the input
        wheels = [{"xyz": [sx * 0.4, sy * 0.3, 0.0]} for sx in (1, -1) for sy in (1, -1)]
        spec = parse_model(paper_doc(wheels=wheels), source="w.toml")
        outs = ["ee_x", "ee_z", "z_s", "theta2"]
    else:
        spec = rocking_paper(tyre=1e6 if variant == "tyre" else None)
        spec = spec.rigid() if variant == "rigid" else spec
        outs = OUTS
    lin = linearize(spec)
    h_in = frf(lin, outs, FREQ).response
    h_w = frf_wheels(lin, outs, FREQ)
    assert h_w.shape == (len(outs), len(lin.input_names()), FREQ.size)
    scale = np.abs(h_in).max(axis=1, keepdims=True)
    assert np.all(np.abs(h_w.sum(axis=1) - h_in) <= 1e-12 * scale)
    one = frf_input(lin, outs, FREQ, "wheel:2").response
    np.testing.assert_array_equal(one, h_w[:, 1])
    if variant != "heave":  # one wheel alone rocks the platform
        assert np.abs(h_w[outs.index("roll_s"), 1]).max() > 0.1


def test_in_phase_is_pure_heave():
    """All wheels in phase = unit heave of the prescribed body: no pitch or roll input."""
    lin = linearize(rocking_paper())
    assert lin.prescribed_names == ("z_u", "pitch_u", "roll_u")
    np.testing.assert_allclose(lin.P.sum(axis=1), [1.0, 0.0, 0.0], atol=1e-15)
    h = frf(lin, ["z_u", "pitch_u", "roll_u"], FREQ).response
    np.testing.assert_allclose(h, np.array([[1.0], [0.0], [0.0]]) * np.ones(FREQ.size), atol=1e-15)
    # the in-phase default is exactly frf()
    a = frf_input(lin, OUTS, FREQ).response
    np.testing.assert_array_equal(a, frf(lin, OUTS, FREQ).response)


def test_travelling_zero_wheelbase_equals_in_phase():
    """Zero wheelbase: two wheels on one axle (heave model), or zero delays (rocking model)."""
    spec = parse_model(paper_doc(wheels=[{"xyz": [0.0, 0.3, 0.0]}, {"xyz": [0.0, -0.3, 0.0]}]))
    lin = linearize(spec)
    trav = frf_input(lin, ["ee_z", "theta2"], FREQ, "travelling", speed=1.5).response
    inph = frf(lin, ["ee_z", "theta2"], FREQ).response
    np.testing.assert_allclose(trav, inph, rtol=1e-13)
    lin = linearize(rocking_paper())
    trav = frf_input(lin, OUTS, FREQ, "travelling", speed=1e300).response  # delays ~ 1e-300 s
    inph = frf(lin, OUTS, FREQ).response
    assert np.all(np.abs(trav - inph) <= 1e-12 * np.abs(inph).max(axis=1, keepdims=True))


@pytest.mark.parametrize("variant", ["rigid", "isolated"])
def test_travelling_pitch_vanishes_at_whole_periods(variant):
    """Wheelbase L = 2a, speed v: the rear wheels lag by tau = L/v. At f = k v / L (k = 1, 2, 3)
    the delay is k whole periods, the rear wheels move in phase with the front ones, and the
    pitch response (prescribed pitch_s on rigid wheels; free pitch_s and prescribed pitch_u
    over symmetric mounts with damping ratio 0.3, negligible arm) is below 1e-12 of its
    largest value on the grid, while at f = (k + 1/2) v / L it is at least 1e-3 of it."""
    a, b, v = 0.5, 0.3, 1.7
    corners = [(sx * a, sy * b) for sx in (1, -1) for sy in (1, -1)]
    spec = box_model([(x, y, 2e4, 0.3) for x, y in corners], corners)
    spec = spec.rigid() if variant == "rigid" else spec
    lin = linearize(spec)
    wheelbase = 2 * a
    whole = np.array([1, 2, 3]) * v / wheelbase
    half = (np.array([0, 1, 2]) + 0.5) * v / wheelbase
    grid = np.sort(np.concatenate([whole, half, np.linspace(0.1, 6.0, 60)]))
    outs = ["pitch_s"] if variant == "rigid" else ["pitch_s", "pitch_u"]
    h = np.abs(frf_input(lin, outs, grid, "travelling", speed=v).response)
    for row in h:
        biggest = row.max()
        assert biggest > 0.1
        for f in whole:
            assert row[np.searchsorted(grid, f)] <= 1e-12 * biggest
        for f in half:
            assert row[np.searchsorted(grid, f)] >= 1e-3 * biggest


def test_track_cross_spectra():
    """S_y = S (|H_L|^2 + |H_R|^2 + 2 gamma Re H_L H_R*): coherence 1 is the travelling FRF."""
    lin = linearize(rocking_paper())
    omega = TWO_PI * FREQ
    h_w = frf_wheels(lin, OUTS, FREQ)
    trav = frf_input(lin, OUTS, FREQ, "travelling", speed=2.0).response
    np.testing.assert_allclose(
        power_transmissibility(lin.spec, h_w, omega, 2.0, 1.0), np.abs(trav), rtol=1e-10
    )
    tracks = track_responses(lin.spec, h_w, omega, 2.0)
    np.testing.assert_allclose(tracks.sum(axis=1), trav, rtol=1e-12)
    s0 = response_psd(lin.spec, h_w, omega, 2.0, 3.0, 0.0)
    np.testing.assert_allclose(s0, 3.0 * (np.abs(tracks) ** 2).sum(axis=1), rtol=1e-12)
    # roll: uncorrelated tracks excite it, identical tracks cancel it on a symmetric platform
    box = box_model([(x, y, 2e4) for x, y in [(0.5, 0.3), (0.5, -0.3), (-0.5, 0.3), (-0.5, -0.3)]],
                    [(0.5, 0.3), (0.5, -0.3), (-0.5, 0.3), (-0.5, -0.3)])  # fmt: skip
    lb = linearize(box)
    hb = frf_wheels(lb, ["roll_s"], FREQ)
    same = response_psd(box, hb, omega, 2.0, 1.0, 1.0)
    indep = response_psd(box, hb, omega, 2.0, 1.0, 0.0)
    assert same.max() <= 1e-14 * indep.max() and indep.max() > 1e-3
    with pytest.raises(ArgumentError):
        response_psd(box, hb, omega, 2.0, 1.0, 1.5)


def test_rms_white_profile():
    """RMS of a flat PSD equals the trapezoidal integral of the power transmissibility."""
    lin = linearize(rocking_paper())
    freq = np.linspace(0.5, 60.0, 400)
    s0 = 1e-6
    rms = rms_response(lin, ["ee_z", "ee_x"], freq, lambda f: np.full_like(f, s0), 1.2, 0.3)
    power = power_transmissibility(lin.spec, frf_wheels(lin, ["ee_z", "ee_x"], freq),
                                   TWO_PI * freq, 1.2, 0.3)  # fmt: skip
    h2 = power**2
    direct = np.sqrt(s0 * np.sum((h2[:, 1:] + h2[:, :-1]) / 2 * np.diff(freq), axis=1))
    np.testing.assert_allclose(rms, direct, rtol=1e-12)


# --------------------------------------------------------------------------- M(q)


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _hom(rot=None, pos=(0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    if rot is not None:
        t[:3, :3] = rot
    t[:3, 3] = pos
    return t


def _inertia3(v):
    v = list(v) + [0.0] * (6 - len(v))
    ixx, iyy, izz, ixy, ixz, iyz = v
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def reference_chain(doc: dict, q: np.ndarray):
    """The chain of a model document at ``q``, numpy only.

    Chain: [z_u (Tz), pitch_u (Ry), roll_u (Rx), unsprung body] -> Tz(height) z_s, pitch_s,
    roll_s, platform body at the CoM -> mount (xyz, rpy = Rz Ry Rx) -> standard D-H rows
    ``Rz(theta + q) Tz(d) Tx(a) Rx(alpha)`` (prismatic: ``d + q``), link CoM and inertia in
    the row's own frame.

    Returns:
        ``(axes, bodies, frames)``: joint axes ``(kind, world origin, world axis)``, bodies
        ``(m, world com, R I R^T, joints before)`` and the world poses of the ``unsprung``
        and ``platform`` CoM frames (4x4).
    """
    plat, iso = doc["platform"], doc.get("isolator")
    axes, bodies = [], []  # axes: (kind, world origin, world axis); bodies: (m, com, R I R^T, n)
    frames = {}
    t = np.eye(4)
    k = 0

    def joint(kind, local_axis):
        nonlocal t, k
        origin, axis = t[:3, 3].copy(), t[:3, :3] @ np.array(local_axis, dtype=float)
        axes.append((kind, origin, axis))
        if kind == "P":
            t = t @ _hom(pos=np.array(local_axis) * q[k])
        else:
            name = "x" if local_axis[0] else "y" if local_axis[1] else "z"
            t = t @ _hom(_rot(name, q[k]))
        k += 1

    def body(mass, com_local, inertia_local):
        rot = t[:3, :3]
        bodies.append((mass, t[:3, :3] @ com_local + t[:3, 3], rot @ inertia_local @ rot.T, k))

    if iso is not None:
        for kind, ax in (("P", (0, 0, 1)), ("R", (0, 1, 0)), ("R", (1, 0, 0))):
            joint(kind, ax)
        body(iso["unsprung_mass"], np.zeros(3), _inertia3(iso["unsprung_inertia"]))
        frames["unsprung"] = t.copy()
    t = t @ _hom(pos=(0.0, 0.0, plat["height"]))
    for kind, ax in (("P", (0, 0, 1)), ("R", (0, 1, 0)), ("R", (1, 0, 0))):
        joint(kind, ax)
    body(plat["mass"], np.zeros(3), _inertia3(plat["inertia"]))
    frames["platform"] = t.copy()
    mount = plat.get("mount", {})
    r, p, y = mount.get("rpy", [0.0, 0.0, 0.0])
    t = t @ _hom(_rot("z", y) @ _rot("y", p) @ _rot("x", r), mount.get("xyz", [0.0, 0.0, 0.0]))
    for link in doc["links"]:
        prismatic = link.get("joint", "revolute") == "prismatic"
        origin, axis = t[:3, 3].copy(), t[:3, 2].copy()
        axes.append(("P" if prismatic else "R", origin, axis))
        theta = link.get("theta", 0.0) + (0.0 if prismatic else q[k])
        d = link.get("d", 0.0) + (q[k] if prismatic else 0.0)
        k += 1
        t = t @ _hom(_rot("z", theta)) @ _hom(pos=(0, 0, d))
        t = t @ _hom(pos=(link.get("a", 0.0), 0, 0)) @ _hom(_rot("x", link.get("alpha", 0.0)))
        body(link["mass"], np.array(link["com"]), _inertia3(link["inertia"]))
    return axes, bodies, frames


def reference_mass_matrix(doc: dict, q: np.ndarray) -> np.ndarray:
    """M(q) = sum m Jv^T Jv + Jw^T R I R^T Jw from the model document, numpy only."""
    axes, bodies, _ = reference_chain(doc, q)
    n = len(q)
    m_mat = np.zeros((n, n))
    for mass, com, inertia, n_before in bodies:
        jv, jw = np.zeros((3, n)), np.zeros((3, n))
        for j in range(n_before):
            kind, origin, axis = axes[j]
            if kind == "P":
                jv[:, j] = axis
            else:
                jv[:, j] = np.cross(axis, com - origin)
                jw[:, j] = axis
        m_mat += mass * jv.T @ jv + jw.T @ inertia @ jw
    return m_mat


@pytest.mark.parametrize("isolated", [True, False])
@pytest.mark.slow
def test_mass_matrix_against_numpy(isolated):
    doc = paper_doc(
        motion="heave-pitch-roll",
        inertia=[12.0, 22.0, 31.0, 0.4, -0.3, 0.2],
        mount={"xyz": [0.12, -0.05, 0.15], "rpy": [0.1, -0.2, 0.3]},
        wheels=[{"xyz": [sx * 0.4, sy * 0.3, -0.15]} for sx in (1, -1) for sy in (1, -1)],
    )
    iso = doc["isolator"]
    k, zeta = iso.pop("stiffness"), iso.pop("damping_ratio")
    iso["mounts"] = [
        {"xyz": [sx * 0.4, sy * 0.3, -0.15], "stiffness": k / 4, "damping_ratio": zeta}
        for sx in (1, -1)
        for sy in (1, -1)
    ]
    if not isolated:
        del doc["isolator"]
    rb = build(parse_model(doc, source="m.toml"))
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = rng.uniform(-1.2, 1.2, rb.nv)
        reference = reference_mass_matrix(doc, q)
        np.testing.assert_allclose(rb.mass_matrix(q), reference, rtol=0, atol=1e-10)


# --------------------------------------------------------------------------- preload stiffness

# Four unequal mounts at different heights, wheels below them, the arm off the centre line:
# the mount loads differ and the sprung weight has pitch and roll moments.
PRELOAD_MOUNTS = [
    ((0.42, 0.31, -0.15), 4.0e4),
    ((0.38, -0.29, -0.10), 3.0e4),
    ((-0.40, 0.27, -0.20), 5.0e4),
    ((-0.36, -0.33, -0.12), 2.5e4),
]
PRELOAD_WHEELS = [
    (0.45, 0.35, -0.25),
    (0.45, -0.35, -0.22),
    (-0.45, 0.35, -0.27),
    (-0.4, -0.3, -0.2),
]


def preload_doc(tyre: float | None) -> dict:
    doc = paper_doc(
        motion="heave-pitch-roll",
        mount={"xyz": [0.12, -0.05, 0.15], "rpy": [0.0, 0.0, 0.3]},
        wheels=[{"xyz": list(w)} for w in PRELOAD_WHEELS],
    )
    iso = doc["isolator"]
    del iso["stiffness"], iso["damping_ratio"]
    iso["mounts"] = [
        {"xyz": list(xyz), "stiffness": k, "damping_ratio": 0.2} for xyz, k in PRELOAD_MOUNTS
    ]
    if tyre is not None:
        iso["tyre_stiffness"] = tyre
    return doc


def _gradient(fun, q0, h):
    out = np.zeros(len(q0))
    for i in range(len(q0)):
        dq = np.zeros(len(q0))
        dq[i] = h
        out[i] = (fun(q0 + dq) - fun(q0 - dq)) / (2 * h)
    return out


def reference_potential(doc: dict, q0: np.ndarray):
    """The total potential ``V(q)`` of a rocking model, numpy only, equilibrium at ``q0``.

    Gravity of every body, the joint springs ``k (q - q0)^2 / 2`` (the servos' constant
    torques are linear in q and leave the Hessian alone), and each mount and tyre as a
    vertical spring ``k (d - L)^2 / 2`` with ``d`` the ground-frame vertical distance of its
    attachment points, from the bodies' poses (a mount joins the platform's point ``r`` to
    the unsprung body's point ``r + (0, 0, height)``; a tyre's wheel point is on the
    unsprung body, its ground point fixed). The rest lengths ``L`` give each spring the
    static load of the loaded equilibrium: the springs' reaction to the generalised gravity
    ``g = dV_g/dq`` (numerical) of the body they carry, ``F_i = k_i t_i u`` with
    ``sum k_i t_i^T t_i u = g`` and ``t_i = dd_i/dq`` (numerical).
    """
    g0 = float(doc["gravity"])
    plat, iso = doc["platform"], doc["isolator"]
    mounts = [(np.array(m["xyz"], dtype=float), m["stiffness"]) for m in iso["mounts"]]
    wheels = [np.array(w["xyz"], dtype=float) for w in plat["wheels"]]
    k_t = iso.get("tyre_stiffness", 0.0) / len(wheels)
    k_joint = np.array([link["stiffness"] for link in doc["links"]])
    lift = np.array([0.0, 0.0, plat["height"]])

    def point_z(frame, local):
        return float((frame[:3, :3] @ local + frame[:3, 3])[2])

    def gravity(q):
        return sum(m * g0 * com[2] for m, com, _, _ in reference_chain(doc, q)[1])

    def mount_d(q):
        fr = reference_chain(doc, q)[2]
        return np.array(
            [point_z(fr["platform"], r) - point_z(fr["unsprung"], r + lift) for r, _ in mounts]
        )

    def tyre_d(q):
        fr = reference_chain(doc, q)[2]
        return np.array([point_z(fr["unsprung"], w + lift) for w in wheels])

    def loads(dist, stiff, dofs):
        rows = np.array(
            [_gradient(lambda q, i=i: dist(q)[i], q0, 1e-6)[dofs] for i in range(len(stiff))]
        )
        g_b = _gradient(gravity, q0, 1e-6)[dofs]
        u = np.linalg.solve(rows.T @ (stiff[:, None] * rows), g_b)
        return stiff * (rows @ u)

    k_m = np.array([k for _, k in mounts])
    rest_m = mount_d(q0) + loads(mount_d, k_m, [3, 4, 5]) / k_m
    k_w = np.full(len(wheels), k_t)
    rest_t = tyre_d(q0) + (loads(tyre_d, k_w, [0, 1, 2]) / k_w if k_t > 0 else 0.0)

    def potential(q):
        v = gravity(q) + 0.5 * np.sum(k_m * (mount_d(q) - rest_m) ** 2)
        v += 0.5 * np.sum(k_joint * (q[6:] - q0[6:]) ** 2)
        return v + 0.5 * np.sum(k_w * (tyre_d(q) - rest_t) ** 2)

    return potential


def _hessian(fun, q0, h):
    n = len(q0)
    out = np.zeros((n, n))
    steps = np.eye(n) * h
    for i in range(n):
        for j in range(i, n):
            a, b = steps[i], steps[j]
            out[i, j] = out[j, i] = (
                fun(q0 + a + b) - fun(q0 + a - b) - fun(q0 - a + b) + fun(q0 - a - b)
            ) / (4 * h * h)
    return out


@pytest.mark.parametrize("tyre", [None, 6e5])
@pytest.mark.slow
def test_preload_stiffness_against_numerical_hessian(tyre):
    """K (springs + gravity stiffness + preload) is the Hessian of the total potential.

    Central differences with h = 1e-4: the truncation error is ~ h^2/6 times the fourth
    derivatives of V (~ 1e5 for the stiff tyres' and mounts' pitch), i.e. ~ 1e-3 (measured:
    3e-4 on mounts, 1.5e-3 with tyres, falling as h^2), and the round-off
    ~ eps |V| / h^2 ~ 2e-16 * 4e3 / 1e-8 ~ 1e-4; entries agree to 0.02 [N/m, N, N m/rad],
    far below the preload terms (~ 10^2) the test is about, and below any term in the mount
    coordinates (~ F x ~ 10^2). The gradient at the configuration (the loaded equilibrium)
    vanishes.
    """
    doc = preload_doc(tyre)
    spec = parse_model(doc, source="preload.toml")
    q_arm = spec.configuration("default")
    lin = linearize(spec, q_arm)
    q0 = np.concatenate([np.zeros(6), q_arm])
    potential = reference_potential(doc, q0)
    grad = _gradient(potential, q0, 1e-5)
    platform_dofs = slice(0, 6) if tyre else slice(3, 6)  # the bodies the springs carry
    assert np.abs(grad[platform_dofs]).max() < 1e-5  # round-off eps |V| / h ~ 1e-7
    hess = _hessian(potential, q0, 1e-4)
    free = [lin.dof_names.index(n) for n in lin.free_names]
    np.testing.assert_allclose(lin.K, hess[np.ix_(free, free)], rtol=0, atol=0.02)
    # the preload is what the spring stiffness misses: > 100 N m/rad here
    i_p, i_r = lin.dof_names.index("pitch_s"), lin.dof_names.index("roll_s")
    f_p, f_r = free.index(i_p), free.index(i_r)
    assert abs(lin.K[f_p, f_p] - lin.K_spring[f_p, f_p]) > 100
    assert abs(lin.K[f_r, f_r] - lin.K_spring[f_r, f_r]) > 100
    if tyre is None:  # the prescribed unsprung body: its rotation loads the sprung one
        b_idx = [lin.dof_names.index(n) for n in lin.prescribed_names]
        np.testing.assert_allclose(lin.B_k, -hess[np.ix_(free, b_idx)] @ lin.P, rtol=0, atol=0.02)
        assert abs(hess[i_p, lin.dof_names.index("pitch_u")]) > 100
        assert abs(hess[i_r, lin.dof_names.index("roll_u")]) > 100
    else:  # the tyres' preload on the unsprung body's own pitch and roll
        for name in ("pitch_u", "roll_u"):
            i = lin.dof_names.index(name)
            assert abs(lin.K[i, i] - lin.K_spring[i, i] - hess_gravity_only(doc, q0)[i, i]) > 10


def hess_gravity_only(doc, q0):
    """Hessian of the gravity potential alone (what Pinocchio's dg/dq gives)."""
    g0 = float(doc["gravity"])

    def gravity(q):
        return sum(m * g0 * com[2] for m, com, _, _ in reference_chain(doc, q)[1])

    return _hessian(gravity, q0, 1e-4)


def test_pitch_and_roll_with_mounts_below_the_com():
    """Four equal mounts at (+-a, +-b) a height h below the CoM, each carrying W/4:
    omega_pitch^2 = (4 k a^2 - W h) / Iyy, omega_roll^2 = (4 k b^2 - W h) / Ixx."""
    a, b, k, h, g = 0.45, 0.3, 2.5e4, 0.25, 9.81
    corners = [(sx * a, sy * b) for sx in (1, -1) for sy in (1, -1)]
    spec = box_model([(x, y, k) for x, y in corners], corners, gravity=g, mount_z=-h)
    weight = (M_P + TINY_LINK["mass"]) * g
    summary = modes(linearize(spec)).summary()
    got = dict(zip(summary["dominant_dof"], summary["natural_frequencies_hz"]))
    assert got["z_s"] == pytest.approx(math.sqrt(4 * k / M_P) / TWO_PI, rel=1e-9)
    pitch = math.sqrt((4 * k * a * a - weight * h) / IYY) / TWO_PI
    roll = math.sqrt((4 * k * b * b - weight * h) / IXX) / TWO_PI
    assert got["pitch_s"] == pytest.approx(pitch, rel=1e-9)
    assert got["roll_s"] == pytest.approx(roll, rel=1e-9)
    # without gravity there is no preload: the z = 0 closed form holds at any height
    summary0 = modes(linearize(spec.without_gravity())).summary()
    got0 = dict(zip(summary0["dominant_dof"], summary0["natural_frequencies_hz"]))
    assert got0["pitch_s"] == pytest.approx(math.sqrt(4 * k * a * a / IYY) / TWO_PI, rel=1e-9)


# --------------------------------------------------------------------------- validation


def _bad(doc, field_part):
    with pytest.raises(SpecError) as err:
        parse_model(doc, source="bad.toml")
    assert field_part in str(err.value) and "bad.toml" in str(err.value)
    return str(err.value)


def test_validation():
    corners = [{"xyz": [sx * 0.4, sy * 0.3, 0.0]} for sx in (1, -1) for sy in (1, -1)]
    line = [{"xyz": [x, 0.0, 0.0]} for x in (-0.4, 0.0, 0.4)]
    _bad(paper_doc(motion="rocking"), "platform.motion")
    _bad(paper_doc(motion="heave-pitch-roll", wheels=line), "platform.wheels")
    _bad(paper_doc(motion="heave-pitch-roll"), "platform.wheels")
    # the one-mount shorthand cannot carry pitch or roll
    _bad(paper_doc(motion="heave-pitch-roll", wheels=corners), "isolator.mounts")
    doc = paper_doc(motion="heave-pitch-roll", wheels=corners)
    iso = doc["isolator"]
    del iso["stiffness"], iso["damping_ratio"]
    iso["mounts"] = [{"xyz": [x, 0.2, 0.0], "stiffness": 1e4, "damping": 10.0} for x in (-1, 0, 1)]
    msg = _bad(copy.deepcopy(doc), "isolator.mounts")
    assert "one line" in msg
    doc["isolator"]["mounts"] = [dict(m, xyz=c["xyz"]) for m, c in zip(iso["mounts"], corners)]
    parse_model(doc, source="ok.toml")  # three corners carry pitch and roll
    mixed = copy.deepcopy(doc)
    mixed["isolator"]["mounts"][0] = {
        "xyz": [0.4, 0.3, 0.0],
        "stiffness": 1e4,
        "damping_ratio": 0.1,
    }
    _bad(mixed, "isolator.mounts")
    both = copy.deepcopy(doc)
    both["isolator"]["stiffness"] = 1e5
    _bad(both, "isolator.stiffness")
    typo = copy.deepcopy(doc)
    typo["isolator"]["mounts"][0]["stifness"] = 1.0
    _bad(typo, "isolator.mounts[0].stifness")
    neg = copy.deepcopy(doc)
    neg["isolator"]["mounts"][1]["stiffness"] = -1.0
    _bad(neg, "isolator.mounts[1].stiffness")


def test_mount_stiffness_changes():
    """with_isolator keeps the heave equivalent; with_mounts sets symmetric mounts."""
    spec = rocking_paper()
    twice = spec.with_isolator(stiffness=2 * spec.isolator.stiffness, damping_ratio=0.3)
    assert [m.stiffness for m in twice.isolator.mounts] == [
        2 * m.stiffness for m in spec.isolator.mounts
    ]
    assert {m.damping_ratio for m in twice.isolator.mounts} == {0.3}
    sym = spec.with_mounts(stiffness=5e4, damping=800.0)
    assert sym.isolator.stiffness == 2e5 and sym.isolator.damping == 3200.0
    with pytest.raises(SpecError):
        load_model("paper").with_mounts(stiffness=1e4)
    with pytest.raises(ArgumentError):
        frf_input(linearize(spec), "ee_z", FREQ, "wheel:9")


@pytest.mark.parametrize("tyre", [None, 8e5])
def test_symmetric_mounts_fast_path(tyre):
    """The mount search's fast path equals a fresh linearisation of the changed model."""
    from platvib.apps.isolation import with_symmetric_mounts

    spec = rocking_paper(tyre=tyre)
    _fast_equals_slow(spec, with_symmetric_mounts)


@pytest.mark.parametrize("tyre", [None, 6e5])
def test_symmetric_mounts_fast_path_from_unequal_mounts(tyre):
    """From unequal mounts the static loads change: the fast path updates their preload."""
    from platvib.apps.isolation import with_symmetric_mounts

    spec = parse_model(preload_doc(tyre), source="preload.toml")
    _fast_equals_slow(spec, with_symmetric_mounts)


def _fast_equals_slow(spec, with_symmetric_mounts):
    lin = linearize(spec, config="folded")
    fast = with_symmetric_mounts(lin, 6e4, 900.0)
    slow = linearize(spec.with_mounts(stiffness=6e4, damping=900.0), config="folded")
    # b_k is round-off (~ eps |K|) when the in-phase input does not rotate the unsprung body
    floor = 1e-15 * np.abs(slow.K).max()
    for key in ("K", "C", "K_spring", "M", "b_m", "b_c", "b_k", "B_k"):
        a, b = getattr(fast, key), getattr(slow, key)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9 * np.abs(b).max() + floor)
    np.testing.assert_allclose(
        modes(fast).natural_frequencies_hz, modes(slow).natural_frequencies_hz, rtol=1e-10
    )


# --------------------------------------------------------------------------- command line


@pytest.mark.slow
def test_cli_frf_inputs(tmp_path):
    path = tmp_path / "rock.toml"
    lines = (
        (BUILTIN_DIR / "paper.toml")
        .read_text()
        .replace(
            "height = 0.2\n",
            'height = 0.2\nmotion = "heave-pitch-roll"\n'
            + "".join(
                f"[[platform.wheels]]\nxyz = [{sx * 0.4}, {sy * 0.3}, -0.15]\n"
                for sx in (1, -1)
                for sy in (1, -1)
            ),
        )
    )
    mounts = "".join(
        f"[[isolator.mounts]]\nxyz = [{sx * 0.4}, {sy * 0.3}, -0.15]\n"
        "stiffness = 37500.0\ndamping_ratio = 0.2\n"
        for sx in (1, -1)
        for sy in (1, -1)
    )
    lines = lines.replace("stiffness = 1.5e5\ndamping_ratio = 0.2\n", mounts)
    path.write_text(lines)  # the built-in model on four wheels, a mount above each
    cmd = [sys.executable, "-m", "platvib", "frf", str(path), "--output", "ee_x", "--points", "5"]
    out = subprocess.run(cmd + ["--speed", "1.5", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    doc_json = json.loads(out.stdout)
    spec = rocking_paper()
    lin = linearize(spec)
    freq = np.asarray(doc_json["frequency_hz"])
    ref = frf_input(lin, "ee_x", freq, "travelling", speed=1.5).response[0]
    np.testing.assert_allclose(doc_json["real"], ref.real, rtol=1e-9, atol=1e-15)
    assert doc_json["input"] == "travelling"
    bad = subprocess.run(cmd + ["--input", "wheel:7"], capture_output=True, text=True)
    assert bad.returncode == 2 and "wheel:7" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
