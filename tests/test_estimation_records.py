"""Issue 24, items 1-4: the whole-record estimator on records made by scipy alone.

The records come from tests/estimation_records.py (scipy's exact zero-order hold, the
analytic response to a multisine, RK4 and solve_ivp): nothing is shared with the
estimator's discretisation. A few seeds each; the 100-seed campaigns are in
scripts/bench_estimation.py (``--campaign``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from estimation_records import record  # noqa: E402

from platvib.apps.estimation import estimate_record, frequency_fit  # noqa: E402
from platvib.cli import main  # noqa: E402

K, B, M = 8000.0, 12.0, 2.0


def _z(values, std, k=K, b=B, m=M):
    return {n: (values[n] - v) / std[n] for n, v in (("stiffness", k), ("damping", b), ("mass", m))}


@pytest.mark.parametrize(
    "force,hold,seed",
    [("white", "dac", 2), ("white", "dac", 3), ("white", "continuous", 0), ("band", "dac", 3)],
)
def test_ordinary_records_fitted_with_their_hold_and_the_truth_inside_3_sigma(force, hold, seed):
    """Item 1: the issue's record (m 2, b 12, k 8000, 1 kHz, 20 s, noise 1e-3 of RMS). The
    upper half of a white force's band is sensor noise (f_n is 10 Hz); the old band test
    refitted that half alone, found k anywhere and refused the record (seeds 2 and 3 of
    the DAC-held white force: chi-square 1.3e4, 23)."""
    t, f, y = record(force=force, hold=hold, seed=seed)
    ff = frequency_fit(t, f, y)
    assert ff.hold == ("zoh" if hold == "dac" else "band-limited")
    assert not ff.warnings, ff.warnings
    z = _z(ff.values, ff.std)
    assert max(abs(v) for v in z.values()) < 3.0, z
    assert ff.std["stiffness"] / K < 1e-4  # answered, not widened away


@pytest.mark.slow
def test_default_answers_the_dac_held_record_by_the_frequency_fit():
    """Item 1: the default reported the EKF under the band-limited hold (5.4 sigma off in
    f_n) on a DAC-held record the frequency fit refused."""
    t, f, y = record(seed=3, duration=10.0)
    rec = estimate_record(t, f, y)
    assert rec.method == "frequency" and rec.hold == "zoh"
    assert rec.ekf is not None and rec.ekf.hold == "zoh"
    z = _z(rec.values, rec.std)
    assert max(abs(v) for v in z.values()) < 3.0, z


@pytest.mark.slow
def test_demo_random_seed_1_inside_3_sigma(capsys, tmp_path):
    """Item 1: ``estimate --demo --excitation random --seed 1`` was 43 sigma off in k."""
    import json

    assert (
        main(
            [
                "estimate",
                "--demo",
                "--excitation",
                "random",
                "--seed",
                "1",
                "--json",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    for name in ("stiffness", "damping", "mass"):
        assert abs(doc[name] - doc["truth"][name]) < 3 * doc["std"][name], name


@pytest.mark.slow
def test_demo_undamped_prints_the_table(capsys, tmp_path):
    """Item 14: ``estimate --demo --damping-ratio 0`` raised ZeroDivisionError printing the
    relative error of a zero truth; it prints the difference instead."""
    assert main(["estimate", "--demo", "--damping-ratio", "0", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("damping ratio"))
    assert "%" not in row and math.isfinite(float(row.split()[-1]))


@pytest.mark.slow
def test_a_step_in_k_is_found_and_the_final_values_reported():
    """Item 3: k steps +20 % half way (8000 -> 9600, a DAC-held white force). The whole-record
    fit answered a blend (8418) with no word of a change."""
    t, f, y = record(seed=1, duration=10.0, step=(5.0, 9600.0))
    rec = estimate_record(t, f, y, method="frequency")
    assert len(rec.change_points) == 1
    cp = rec.change_points[0]
    assert cp.window_s[0] - 1e-3 <= 5.0 <= cp.window_s[1] + 1e-3
    assert abs(cp.time_s - 5.0) < 0.7
    z = _z(rec.values, rec.std, k=9600.0)
    assert max(abs(v) for v in z.values()) < 3.0, z
    assert abs(cp.before.values["stiffness"] - K) < 3 * cp.before.std["stiffness"]
    assert any("change at about" in w for w in rec.warnings)
    doc = rec.to_dict()
    assert doc["change_points"][0]["after"]["stiffness"] == rec.values["stiffness"]
    assert set(doc["change_points"][0]) >= {"time_s", "before", "after"}


@pytest.mark.slow
def test_a_constant_record_has_no_change_point():
    t, f, y = record(seed=4, duration=10.0, force="band")
    rec = estimate_record(t, f, y, method="frequency")
    assert rec.change_points == () and rec.to_dict()["change_points"] == []


@pytest.mark.parametrize("channel", ["position", "force"])
def test_a_clipped_sensor_is_refused(channel):
    """Item 4: a sensor saturated at half the peak was answered with no warning."""
    from platvib.errors import EstimationError

    t, f, y = record(seed=0, duration=4.0)
    if channel == "position":
        y = np.clip(y, -0.5 * np.abs(y).max(), 0.5 * np.abs(y).max())
    else:
        f = np.clip(f, -0.5 * np.abs(f).max(), 0.5 * np.abs(f).max())
    with pytest.raises(EstimationError, match="is clipped"):
        estimate_record(t, f, y)


def test_a_quantised_or_binary_channel_is_not_called_clipped():
    from platvib.apps.estimation.data import clipping_problem

    t, f, y = record(seed=0, duration=4.0)
    assert clipping_problem(f, y) is None
    assert clipping_problem(np.sign(f), np.round(y / np.abs(y).max() * 60)) is None


@pytest.mark.slow
def test_a_second_mass_is_refused():
    """Item 4: a 0.4 kg mass on a 3000 N/m spring hanging on the measured 2 kg one: the
    1-DOF fit answered k 9274 +- 70 with no warning."""
    from platvib.errors import EstimationError

    t, f, y = record(seed=0, duration=8.0, extra=(0.4, 3000.0, 2.0))
    with pytest.raises(EstimationError, match="not that of a linear 1-DOF system"):
        estimate_record(t, f, y)


@pytest.mark.slow
def test_a_stiffening_spring_is_refused():
    """Item 4: 30 % cubic stiffening at the RMS deflection (RK4 at 8x the sample rate)."""
    from estimation_records import cubic_record

    from platvib.errors import EstimationError

    t, f, y = cubic_record(seed=0, duration=4.0)
    with pytest.raises(EstimationError, match="not that of a linear 1-DOF system"):
        estimate_record(t, f, y)


@pytest.mark.slow
def test_ekf_method_on_a_step_record_is_checked_against_the_values_after_it():
    """Item 3: ``--method ekf`` on a step record exited with "its intersample model does not
    fit the record" (its final value was compared with the whole record's blend)."""
    t, f, y = record(seed=1, duration=10.0, step=(5.0, 9600.0))
    rec = estimate_record(t, f, y, method="ekf")
    assert rec.method == "ekf" and len(rec.change_points) == 1
    assert abs(rec.values["stiffness"] / 9600.0 - 1) < 0.01
    assert abs(rec.values["stiffness"] - 9600.0) < 3 * rec.std["stiffness"]


@pytest.mark.parametrize("hold", ["dac", "continuous"])
def test_noise_free_records_are_answered(hold):
    """Round-off (and the transient's truncation) of a noise-free record is no model error:
    the structure and band tests weigh bins with a floor relative to the response."""
    t, f, y = record(seed=2, duration=10.0, noise=0.0, hold=hold)
    ff = frequency_fit(t, f, y)
    assert not ff.warnings, ff.warnings
    assert abs(ff.values["stiffness"] / K - 1) < 1e-6
    assert abs(ff.values["stiffness"] - K) < 3 * ff.std["stiffness"]


def _undamped_chirp(method: str, seed: int):
    """``m y'' + k y = f`` (k 1e4, m 1, b = 0) under a log chirp f_n/5 -> 4 f_n, 1 kHz,
    10 s, discretised by scipy (``cont2discrete``: ``foh`` is a force linear between its
    samples, ``zoh`` a DAC), sensor noise 1e-3 of the RMS."""
    import scipy.signal
    from estimation_records import state_space

    k, m, rate, n = 1.0e4, 1.0, 1000.0, 10001
    t = np.arange(n) / rate
    fn = math.sqrt(k / m) / (2 * math.pi)
    lo, hi, span = fn / 5, 4 * fn, t[-1]
    f = 10.0 * np.sin(2 * math.pi * lo * span / math.log(hi / lo) * ((hi / lo) ** (t / span) - 1))
    A, Bm, C = state_space(k, 0.0, m)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, Bm, C, np.zeros((1, 1))), 1 / rate, method)
    _, y, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, 1 / rate), f)
    y = y[:, 0]
    y = y + 1e-3 * np.sqrt(np.mean(y**2)) * np.random.default_rng(seed).standard_normal(n)
    return t, f, y, k, m


@pytest.mark.parametrize("method,seed", [("foh", 0), ("foh", 1), ("zoh", 0), ("zoh", 1)])
def test_undamped_record_truth_inside_3_sigma(method, seed):
    """``estimate --demo --damping-ratio 0`` reported k 10008.4 +- 0.225 (37 sigma): an
    undamped record's information is all at its resonance, where the holds differ only
    by a gain (``sinc^2(w h / 2)``, 0.084 % at 16 Hz and 1 kHz) that k and m absorb
    together, so the residuals could not tell the ramped force from a smooth one and the
    band-limited fit's tight bar ignored the choice; and under a DAC the fit in log b
    could not reach b = 0 (std 0, or 7e10 sigma)."""
    t, f, y, k, m = _undamped_chirp(method, seed)
    ff = frequency_fit(t, f, y)
    z = _z(ff.values, ff.std, k=k, b=0.0, m=m)
    assert max(abs(v) for v in z.values()) < 3.0, (ff.hold, z, ff.warnings)
    assert ff.std["stiffness"] / k < 1e-3  # widened to the holds' difference, not away


@pytest.mark.slow
def test_a_biased_window_on_a_constant_stiff_record_is_not_a_change(tmp_path, capsys):
    """The stiff demo (k 1e6, m 1, f_n 0.16 f_s, a chirp) holds k constant, but one narrow
    window of its chirp sat 19 sigma off: the detector reported 'k 9.9993e5 -> 9.9998e5' and
    answered the after-change segment. A change must be confirmed by the fits of the two
    sides (a step over 0.5 % and 5 of their std): none here, the whole record answers."""
    argv = ["estimate", "--demo", "--stiffness", "1e6", "--mass", "1", "--damping-ratio", "0.01"]
    argv += ["--excitation", "chirp", "--seed", "0", "--json", "--out", str(tmp_path)]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["change_points"] == [], doc["warnings"]
    assert abs(doc["stiffness"] - 1e6) < 3 * doc["std"]["stiffness"]


@pytest.mark.parametrize("column", [1, 2])
def test_a_spike_is_named_not_read_as_clipping(tmp_path, capsys, column):
    """Found by the fuzzer: one force or position sample scaled by 1e12 raised numpy's
    LinAlgError in the band test, or was called a clipped channel (every other sample 'at
    its smallest value'). It is a spike: one line naming the column and the sample."""
    t, f, y = record(seed=3, duration=5.0)
    data = np.c_[t, f, y]
    data[2500, column] *= 1e12
    path = tmp_path / "spike.csv"
    np.savetxt(path, data, delimiter=",", header="t,f,y", comments="", fmt="%.17g")
    assert main(["estimate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "spike" in err and "sample 2500" in err
    assert ("'f'" if column == 1 else "'y'") in err
