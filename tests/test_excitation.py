"""Ground PSDs (ISO 8608, white, tables) and RMS responses: closed forms first."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from platvib.analysis.excitation import (
    ISO_8608_CLASSES,
    TabulatedPSD,
    iso8608,
    psd_from_csv,
    quadrature,
    response_statistics,
    white,
)
from platvib.analysis.frf import frf
from platvib.analysis.linear import linearize
from platvib.analysis.modes import modes
from platvib.errors import ArgumentError, DataError, PlatvibError
from platvib.model.spec import Isolator, Link, ModelSpec, Platform

TWO_PI = 2.0 * math.pi
M_PLATFORM = 100.0
M_LINK = 1e-6


def one_dof(stiffness=4.0e4, zeta=0.2, *, tyre=None, damping=None, unsprung=10.0) -> ModelSpec:
    """A platform on the isolator with a negligible arm: one tiny link turning about the
    vertical axis, so it cannot move the tool vertically (ee_z = z_u + z_s + const)."""
    link = Link(
        name="theta1",
        joint="revolute",
        theta=0.0,
        d=0.0,
        a=0.01,
        alpha=0.0,
        mass=M_LINK,
        com=(0.0, 0.0, 0.0),
        inertia=(1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0),
        stiffness=1.0e3,
        damping_ratio=0.1,
    )
    iso = Isolator(
        unsprung_mass=unsprung,
        unsprung_inertia=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0),
        stiffness=stiffness,
        damping=damping,
        damping_ratio=None if damping is not None else zeta,
        tyre_stiffness=tyre,
    )
    return ModelSpec(
        name="one_dof",
        description="1-DOF isolator",
        gravity=0.0,
        platform=Platform(mass=M_PLATFORM, inertia=(2.0, 2.0, 2.0, 0.0, 0.0, 0.0), height=0.2),
        isolator=iso,
        links=(link,),
        configurations={"default": (0.3,)},
    )


def transmissibility(r, zeta):
    r = np.asarray(r, dtype=float)
    return np.sqrt((1 + (2 * zeta * r) ** 2) / ((1 - r**2) ** 2 + (2 * zeta * r) ** 2))


def closed_form_t2(r1, r2, zeta, power):
    """int_{r1}^{r2} T(r)^2 r^power dr for power 0 or -2, by partial fractions (zeta < 1).

    T^2 = (1 + 4 z^2 r^2) / ((r^2 - a)(r^2 - conj a)), a = (sqrt(1 - z^2) + i z)^2, |a| = 1;
    int dr / (r^2 - a) = ln((r - s)/(r + s)) / (2 s), s = sqrt(a) (no branch cut is crossed
    for real r, since Im(r -+ s) = -+Im s never vanishes).
    """
    s = math.sqrt(1 - zeta**2) + 1j * zeta
    a = s * s

    def prim(r):
        return (np.log(r - s) - np.log(r + s)) / (2 * s)

    coef = (1 + 4 * zeta**2 * a) / (a - a.conjugate())
    if power == 0:
        return 2.0 * (coef * (prim(r2) - prim(r1))).real
    assert power == -2
    # T^2 / r^2 = 1/(|a|^2 r^2) + coef/a /(r^2 - a) + conj
    return (1.0 / r1 - 1.0 / r2) + 2.0 * (coef / a * (prim(r2) - prim(r1))).real


# --------------------------------------------------------------------------- PSDs


def test_iso8608_classes_and_temporal_psd():
    assert list(ISO_8608_CLASSES) == list("ABCDEFGH")
    expected = [16, 64, 256, 1024, 4096, 16384, 65536, 262144]
    assert np.allclose(
        [ISO_8608_CLASSES[c] for c in "ABCDEFGH"], np.array(expected) * 1e-6, rtol=1e-15
    )
    psd = iso8608("c", speed=2.5)
    assert psd.road_class == "C"
    n = np.array([0.01, 0.1, 1.0, 3.0])
    assert np.allclose(psd.spatial(n), 256e-6 * (n / 0.1) ** -2, rtol=1e-14)
    f = np.array([0.5, 1.0, 10.0, 80.0])
    # G(f) = G_d(f/v)/v = G_d(n0) n0^2 v / f^2
    assert np.allclose(psd(f), psd.spatial(f / 2.5) / 2.5, rtol=1e-14)
    assert np.allclose(psd(f), 256e-6 * 0.01 * 2.5 / f**2, rtol=1e-14)


@pytest.mark.parametrize("bad", ["I", "", "AB", "z"])
def test_unknown_iso_class(bad):
    with pytest.raises(ArgumentError, match="valid: A, B, C, D, E, F, G, H"):
        iso8608(bad, 1.0)


@pytest.mark.parametrize("speed", [-1.0, 0.0, math.inf, math.nan])
def test_bad_speed(speed):
    with pytest.raises(ArgumentError, match="speed"):
        iso8608("C", speed)


def test_psd_tables(tmp_path):
    iso = iso8608("D", 1.5)
    f = np.geomspace(0.5, 200.0, 7)
    temporal = tmp_path / "t.csv"
    temporal.write_text(
        "frequency_hz,psd\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(f, iso(f)))
    )
    table = psd_from_csv(temporal)
    probe = np.geomspace(0.5, 200.0, 50)
    assert np.allclose(table(probe), iso(probe), rtol=1e-12)  # log-log is exact for a power law
    n = f / 1.5
    spatial = tmp_path / "s.csv"
    spatial.write_text(
        "n,gd\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(n, iso.spatial(n)))
    )
    assert np.allclose(psd_from_csv(spatial, speed=1.5)(probe), iso(probe), rtol=1e-12)
    with pytest.raises(ArgumentError, match="speed"):
        psd_from_csv(spatial)
    with pytest.raises(DataError, match="covers"):
        table.check_band((0.1, 10.0))
    bad = tmp_path / "bad.csv"
    bad.write_text("freq,value\n1,2\n")
    with pytest.raises(DataError, match="frequency_hz,psd"):
        psd_from_csv(bad)
    bad.write_text("frequency_hz,psd\n2,1e-6\n1,1e-6\n")
    with pytest.raises(DataError, match="increasing"):
        psd_from_csv(bad)
    bad.write_text("frequency_hz,psd\n1,1e-6\n2,oops\n")
    with pytest.raises(DataError, match="line 3"):
        psd_from_csv(bad)
    with pytest.raises(DataError, match="cannot read"):
        psd_from_csv(tmp_path / "missing.csv")
    assert isinstance(table, TabulatedPSD)


# --------------------------------------------------------------------------- integration


def test_quadrature_is_exact_for_powers_of_f():
    freq, w = quadrature((2.0, 50.0), 513)
    assert freq[0] == 2.0 and freq[-1] == 50.0
    assert abs(w.sum() - 48.0) / 48.0 < 1e-9
    assert abs((w / freq**2).sum() - (1 / 2 - 1 / 50)) / (1 / 2 - 1 / 50) < 1e-9
    with pytest.raises(ArgumentError):
        quadrature((2.0, 50.0), 10)


def test_weighting_of_velocity_and_acceleration():
    """H = 1 on ISO: mean squares G_d(n0) n0^2 v int (2 pi f)^(2p) f^-2 df in closed form."""
    psd = iso8608("B", 2.0)
    c = 64e-6 * 0.01 * 2.0
    f1, f2 = 0.5, 40.0
    stats = response_statistics(lambda f: np.ones_like(f), psd, (f1, f2), outputs="one")
    assert stats.converged
    ms_d = c * (1 / f1 - 1 / f2)
    ms_v = c * TWO_PI**2 * (f2 - f1)
    ms_a = c * TWO_PI**4 * (f2**3 - f1**3) / 3
    assert abs(stats.rms("one") ** 2 - ms_d) / ms_d < 1e-9
    assert abs(stats.rms("one", "velocity") ** 2 - ms_v) / ms_v < 1e-9
    assert abs(stats.rms("one", "acceleration") ** 2 - ms_a) / ms_a < 1e-9


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.7])
def test_one_dof_rms_closed_form_math(zeta):
    """|T|^2 integrated against white and ISO PSDs equals the partial-fraction closed form."""
    fn = 3.0
    f1, f2 = 0.2, 150.0
    h = lambda f: transmissibility(np.asarray(f) / fn, zeta) + 0j  # noqa: E731
    s0 = 2e-6
    stats = response_statistics(h, white(s0), (f1, f2), outputs="T")
    exact = s0 * fn * closed_form_t2(f1 / fn, f2 / fn, zeta, 0)
    assert stats.converged and stats.relative_change <= stats.rtol
    assert abs(stats.rms("T") - math.sqrt(exact)) / math.sqrt(exact) < 1e-6
    iso = iso8608("E", 0.8)
    c = 4096e-6 * 0.01 * 0.8  # G(f) = c / f^2
    stats = response_statistics(h, iso, (f1, f2), outputs="T")
    exact = c / fn * closed_form_t2(f1 / fn, f2 / fn, zeta, -2)
    assert abs(stats.rms("T") - math.sqrt(exact)) / math.sqrt(exact) < 1e-6


def test_closed_form_helper_against_quad():
    """The closed form of the test itself, against scipy quad (guards the test)."""
    for zeta in (0.1, 0.5):
        for power in (0, -2):
            num = integrate.quad(
                lambda r, z=zeta, p=power: transmissibility(r, z) ** 2 * r**p,
                0.3,
                20.0,
                points=[1.0],
                epsabs=0,
                epsrel=1e-12,
                limit=200,
            )[0]
            assert abs(closed_form_t2(0.3, 20.0, zeta, power) - num) / num < 1e-10


def test_not_converged_is_reported():
    h = lambda f: transmissibility(np.asarray(f) / 3.0, 0.01) + 0j  # noqa: E731
    stats = response_statistics(h, white(1e-6), (1.0, 100.0), initial_points=9, max_points=33)
    assert not stats.converged and stats.points == 33 and stats.relative_change > stats.rtol


def test_bad_band():
    for band in [(0.0, 10.0), (10.0, 1.0), (-1.0, 5.0)]:
        with pytest.raises(ArgumentError, match="band_hz"):
            response_statistics(lambda f: np.ones_like(f), white(1e-6), band)


# --------------------------------------------------------------------------- the model


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.5, 1.0])
def test_one_dof_transmissibility_of_the_model(zeta):
    k = 4.0e4
    lin = linearize(one_dof(k, zeta), config="default")
    m = M_PLATFORM + M_LINK  # M[z_s, z_s]
    assert lin.M_full[1, 1] == pytest.approx(m, rel=1e-14)
    fn = math.sqrt(k / m) / TWO_PI
    r = np.array([0.1, 0.5, 0.9, 1.0, 1.1, math.sqrt(2.0), 2.0, 5.0, 20.0])
    h = frf(lin, "ee_z", r * fn).magnitude()
    assert np.allclose(h, transmissibility(r, zeta), rtol=1e-9, atol=0)
    assert abs(h[5] - 1.0) < 1e-9  # T(sqrt 2) = 1 for every zeta


@pytest.mark.parametrize("zeta", [0.1, 0.4])
def test_one_dof_model_rms_white_and_iso(zeta):
    k = 4.0e4
    lin = linearize(one_dof(k, zeta), config="default")
    fn = math.sqrt(k / (M_PLATFORM + M_LINK)) / TWO_PI
    f1, f2 = 0.3, 120.0
    s0 = 1e-6
    stats = response_statistics(lin, white(s0), (f1, f2), outputs=("ee_z", "z_s"))
    assert stats.outputs == ("ee_z", "z_s") and stats.units == ("m", "m")
    exact = s0 * fn * closed_form_t2(f1 / fn, f2 / fn, zeta, 0)
    assert abs(stats.rms("ee_z") - math.sqrt(exact)) / math.sqrt(exact) < 1e-6
    iso = iso8608("C", 1.0)
    stats = response_statistics(lin, iso, (f1, f2))
    exact = 256e-6 * 0.01 * 1.0 / fn * closed_form_t2(f1 / fn, f2 / fn, zeta, -2)
    assert abs(stats.rms("ee_z") - math.sqrt(exact)) / math.sqrt(exact) < 1e-6
    doc = stats.to_dict()
    assert doc["band_hz"] == [f1, f2] and doc["grid"] == "log" and doc["converged"]


def quarter_car_body(f, ms, mu, ks, cs, kt):
    """Body displacement over ground displacement of the 2-DOF quarter car (absolute coords)."""
    w = TWO_PI * np.asarray(f, dtype=float)
    zs = ks + 1j * w * cs
    a11 = -ms * w**2 + zs
    a22 = -mu * w**2 + zs + kt
    det = a11 * a22 - zs * zs
    return zs * kt / det


def test_quarter_car_frequencies_and_rms_acceleration():
    ms, mu, ks, cs, kt = M_PLATFORM + M_LINK, 12.0, 3.0e4, 900.0, 2.5e5
    spec = one_dof(ks, damping=cs, tyre=kt, unsprung=mu)
    lin = linearize(spec, config="default")
    assert lin.input_name == "z_g" and lin.free_names[:2] == ("z_u", "z_s")
    # two natural frequencies: ms mu w^4 - (ks mu + (ks + kt) ms) w^2 + ks kt = 0
    b = ks * mu + (ks + kt) * ms
    disc = math.sqrt(b * b - 4 * ms * mu * ks * kt)
    w2 = np.array([(b - disc), (b + disc)]) / (2 * ms * mu)
    fn = np.sqrt(w2) / TWO_PI
    got = modes(lin).natural_frequencies_hz
    assert np.allclose(got[:2], fn, rtol=1e-9)
    # body (= tool: the arm cannot move it vertically) response equals the 2-DOF closed form
    f = np.geomspace(0.5, 100.0, 40)
    assert np.allclose(
        frf(lin, "ee_z", f).response[0], quarter_car_body(f, ms, mu, ks, cs, kt), rtol=1e-9
    )
    # RMS body acceleration on ISO 8608 class D at 3 m/s, against a direct integration
    iso = iso8608("D", 3.0)
    band = (0.5, 80.0)
    stats = response_statistics(lin, iso, band)
    num = integrate.quad(
        lambda x: (
            (TWO_PI * x) ** 4
            * abs(quarter_car_body(x, ms, mu, ks, cs, kt)) ** 2
            * 1024e-6
            * 0.01
            * 3.0
            / x**2
        ),
        *band,
        points=list(fn),
        epsabs=0,
        epsrel=1e-11,
        limit=500,
    )[0]
    assert stats.converged
    assert abs(stats.rms("ee_z", "acceleration") - math.sqrt(num)) / math.sqrt(num) < 1e-6


def test_errors_are_platvib_errors():
    with pytest.raises(PlatvibError):
        white(-1.0)
    with pytest.raises(PlatvibError):
        TabulatedPSD(np.array([1.0]), np.array([1.0]))


def test_every_output_of_the_model_relative_and_joint():
    """outputs=None gives every free DOF and the tool; the isolator's relative deflection
    z_s/z_u = -r^2/(1 - r^2 + 2 i zeta r) integrates to its direct quadrature."""
    k, zeta = 4.0e4, 0.3
    lin = linearize(one_dof(k, zeta), config="default")
    fn = math.sqrt(k / (M_PLATFORM + M_LINK)) / TWO_PI
    band = (0.5, 60.0)
    stats = response_statistics(lin, white(1e-6), band, outputs=None)
    assert stats.outputs == ("z_s", "theta1", "ee_x", "ee_y", "ee_z")
    assert stats.units == ("m", "rad", "m", "m", "m")
    num = integrate.quad(
        lambda f: 1e-6 * (f / fn) ** 4 / ((1 - (f / fn) ** 2) ** 2 + (2 * zeta * f / fn) ** 2),
        *band,
        points=[fn],
        epsabs=0,
        epsrel=1e-12,
    )[0]
    assert abs(stats.rms("z_s") - math.sqrt(num)) / math.sqrt(num) < 1e-6
    assert stats.rms("theta1") < 1e-6 * stats.rms("ee_z")  # the turning link is not excited
