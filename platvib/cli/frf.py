"""``platvib frf``: frequency response from the input displacement to an output."""

from __future__ import annotations

from platvib.cli.common import (
    add_frequency_args,
    add_html_arg,
    add_model_args,
    check_linear,
    emit_json,
    info,
    load,
    write_html,
)

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser(
        "frf", help="frequency response from the ground input to an output", description=__doc__
    )
    add_model_args(p)
    p.add_argument(
        "--output", default="ee_z", help="a DOF name or ee_x, ee_y, ee_z (default: ee_z)"
    )
    add_frequency_args(p)
    p.add_argument(
        "--input",
        default=None,
        metavar="NAME",
        help="ground input: in-phase or floor (all wheels, default), wheel:N (wheel N alone, "
        "1-based), or travelling (each wheel sees the profile after its wheelbase delay; needs "
        "--speed); or the platform's own acceleration ax, ay, yaw (outputs relative to the "
        "platform, per m/s^2 or rad/s^2)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="V",
        help="travel speed [m/s] of the travelling profile (implies --input travelling)",
    )
    p.add_argument(
        "--track-coherence",
        type=float,
        default=None,
        metavar="G",
        help="left-right track correlation in [0, 1] of the travelling profile; below 1 the "
        "result is the power transmissibility sqrt(S_y/S) (magnitude only, no phase)",
    )
    p.add_argument(
        "--iso-class",
        metavar="A-H",
        help="also give the RMS displacement and acceleration of the output on this ISO 8608 "
        "floor driven at --speed (band fmin-fmax, 4001 log points, trapezoidal rule)",
    )
    p.add_argument("--csv", metavar="FILE", help="write the response as CSV")
    p.add_argument(
        "--plot",
        metavar="FILE.png|svg|pdf",
        help="write a Bode diagram (magnitude only for --track-coherence < 1), drawn on a grid "
        "densified around the modes, the true peak and the natural frequencies marked",
    )
    add_html_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from platvib.analysis.frf import frequency_grid, frf
    from platvib.analysis.linear import linearize

    spec, q = load(args)
    freq = frequency_grid(args.fmin, args.fmax, args.points, args.log)
    lin = linearize(spec, q)
    check_linear(args, lin)
    which = _input_choice(args)
    rms = _rms(args, lin, which) if args.iso_class else None
    if which == "travelling" and args.track_coherence not in (None, 1.0):
        return _run_power(args, lin, freq, rms)
    if which in ("ax", "ay", "yaw"):  # the platform's planar acceleration
        from platvib.analysis.platform_input import frf_platform

        resp = frf_platform(lin, args.output, freq, which)
    elif which == "in-phase":
        resp = frf(lin, args.output, freq)
    else:
        from platvib.analysis.frf import frf_input

        resp = frf_input(lin, args.output, freq, which, speed=args.speed)
    if args.csv:
        resp.write_csv(args.csv)
        info(args, f"wrote {args.csv}")
    if args.plot:
        from platvib.plot import bode
        from platvib.plot.responses import pose_text

        bode(
            [resp],
            labels=[f"{spec.name} {lin.variant}"],
            path=args.plot,
            title=f"{spec.name}: {resp.input_name} -> {args.output}",
            pose=pose_text(lin),
        )
        info(args, f"wrote {args.plot}")
    peak = resp.peak_info()  # the true maximum over the band, from the model
    write_html(args, "frf_report", spec, q, dict(resp.to_dict(), peak=peak.to_dict()), resp)
    if args.json:
        doc = resp.to_dict()
        doc["peak"] = peak.to_dict()
        if rms is not None:
            doc["rms"] = rms
        emit_json(doc)
    else:
        _print_rms(rms)
        print(
            f"{resp.input_name} -> {args.output} [{resp.units[0]}], {freq.size} points "
            f"{freq[0]:g}-{freq[-1]:g} Hz: {peak.describe()}"
        )
        if not args.csv and not args.plot:
            unit = f"|H| [{resp.units[0]}]"
            print(f"{'f [Hz]':>10} {unit:>12} {'|H| [dB]':>9} {'phase [deg]':>12}")
            mag, db, ph = resp.magnitude(), resp.magnitude_db(), resp.phase_deg()
            for i in range(freq.size):
                print(f"{freq[i]:10.4f} {mag[i]:12.6g} {db[i]:9.3f} {ph[i]:12.3f}")
    return 0


def _input_choice(args) -> str:
    """The ground input the flags ask for: in-phase, wheel:N or travelling."""
    from platvib.errors import ArgumentError

    which = "in-phase" if args.input == "floor" else args.input
    if which in ("ax", "ay", "yaw") and (args.speed is not None or args.iso_class):
        raise ArgumentError(f"--input {which} takes no --speed or --iso-class", field="--input")
    if which is None:
        which = "travelling" if args.speed is not None else "in-phase"
    if which != "travelling" and args.speed is not None and not args.iso_class:
        raise ArgumentError(
            f"--speed applies to --input travelling or --iso-class, not {which}", field="--speed"
        )
    if args.iso_class and args.speed is None:
        raise ArgumentError("--iso-class needs --speed V [m/s]", field="--speed")
    if which != "travelling" and args.track_coherence is not None:
        raise ArgumentError(
            "--track-coherence applies to the travelling profile (give --speed)",
            field="--track-coherence",
        )
    if which == "travelling" and args.speed is None:
        raise ArgumentError("--input travelling needs --speed V [m/s]", field="--speed")
    return which


def _rms(args, lin, which: str) -> dict:
    """RMS displacement and acceleration of the output on the ISO 8608 floor."""
    import numpy as np

    from platvib.analysis.excitation import iso8608
    from platvib.analysis.responses import rms_response

    psd = iso8608(args.iso_class, args.speed)
    grid = np.geomspace(args.fmin, args.fmax, 4001)
    coherence = 1.0 if args.track_coherence is None else args.track_coherence
    kw = dict(speed=args.speed, coherence=coherence, input=which)
    disp = rms_response(lin, args.output, grid, psd, **kw)[0]
    acc = rms_response(lin, args.output, grid, psd, acceleration=True, **kw)[0]
    return {
        "iso_class": psd.road_class,
        "speed_m_s": args.speed,
        "input": which,
        "track_coherence": coherence if which == "travelling" else None,
        "band_hz": [args.fmin, args.fmax],
        "points": int(grid.size),
        "displacement": float(disp),
        "acceleration": float(acc),
        "units": lin.output_units(args.output).split("/")[0],
    }


def _print_rms(rms: dict | None) -> None:
    if rms is None:
        return
    u = rms["units"]
    print(
        f"ISO 8608 class {rms['iso_class']} at {rms['speed_m_s']:g} m/s ({rms['input']}, "
        f"{rms['band_hz'][0]:g}-{rms['band_hz'][1]:g} Hz): RMS {rms['displacement']:.6g} {u}, "
        f"RMS acceleration {rms['acceleration']:.6g} {u}/s^2"
    )


def _run_power(args, lin, freq, rms=None) -> int:
    """Travelling profile with partly coherent tracks: the power transmissibility."""
    import numpy as np

    from platvib.analysis.frf import TWO_PI, frf_wheels
    from platvib.analysis.peaks import drawing_grid, mode_frequencies, sampled_peak
    from platvib.analysis.responses import power_transmissibility

    def power(f_hz):
        f_hz = np.asarray(f_hz, dtype=float)
        h_w = frf_wheels(lin, [args.output], f_hz)
        return power_transmissibility(
            lin.spec, h_w, TWO_PI * f_hz, args.speed, args.track_coherence
        )[0]

    mag = power(freq)
    units = lin.output_units(args.output)
    # the true maximum: every local maximum of a grid densified around the modes, refined
    poles = mode_frequencies(lin)
    dense = np.union1d(drawing_grid(float(freq.min()), float(freq.max()), poles), freq)
    dense_mag = power(dense)
    peak = sampled_peak(dense, dense_mag, lambda f: float(power([f])[0]))
    if args.csv:
        _write_power_csv(args.csv, freq, mag, units)
        info(args, f"wrote {args.csv}")
    if args.plot:  # magnitude only: a power transmissibility has no phase
        from platvib.plot.responses import pose_text, transmissibility_plot

        transmissibility_plot(
            dense,
            dense_mag,
            label=f"{lin.spec.name} {lin.variant}, v = {args.speed:g} m/s, "
            f"coherence {args.track_coherence:g}",
            unit=units,
            peak=peak,
            natural_hz=np.abs(poles) / TWO_PI,
            path=args.plot,
            title=f"{lin.spec.name}: travelling -> {args.output}, power transmissibility\n"
            f"{pose_text(lin)}",
        )
        info(args, f"wrote {args.plot}")
    if args.html:
        info(args, "--html needs a complex response: not written for --track-coherence < 1")
    if args.json:
        none = [None] * freq.size
        emit_json(
            {
                "input": "travelling",
                "output": args.output,
                "units": units,
                "speed_m_s": args.speed,
                "track_coherence": args.track_coherence,
                "kind": "power transmissibility sqrt(S_y/S)",
                "frequency_hz": freq.tolist(),
                "magnitude": mag.tolist(),
                "phase_deg": none,
                "real": none,
                "imag": none,
                "peak": peak.to_dict(),
                **({"rms": rms} if rms is not None else {}),
            }
        )
    else:
        _print_rms(rms)
        print(
            f"travelling (v = {args.speed:g} m/s, track coherence {args.track_coherence:g}) -> "
            f"{args.output} [{units}], power transmissibility: {peak.describe()}"
        )
        if not args.csv:
            print(f"{'f [Hz]':>10} {'|H| [' + units + ']':>12}")
            for k in range(freq.size):
                print(f"{freq[k]:10.4f} {mag[k]:12.6g}")
    return 0


def _write_power_csv(path, freq, mag, units: str) -> None:
    """The power transmissibility as CSV: frequency_hz, magnitude_<unit>, magnitude_db."""
    import numpy as np

    from platvib.analysis.frf import unit_token

    with np.errstate(divide="ignore"):
        db = 20.0 * np.log10(mag)
    from platvib.fileio import atomic_write

    with atomic_write(path, "w", newline="", field="--csv") as fh:  # never a cut file
        np.savetxt(
            fh,
            np.column_stack([freq, mag, db]),
            delimiter=",",
            header=f"frequency_hz,magnitude_{unit_token(units)},magnitude_db",
            comments="",
            fmt="%.12g",
        )
