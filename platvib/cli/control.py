"""``platvib control``: active and semi-active isolation, designed on the model.

An actuator in parallel with the isolator (one per mount; the model's optional
``[isolator.actuator]`` table gives its force and stroke limits, bandwidth, sample rate
and the sensor noise) is driven by --controller: ``passive`` (the best passive isolator
under the model's sag limit, the baseline), ``skyhook`` (ideal skyhook on the platform's
absolute velocity, --skyhook-damping N s/m), ``semi-active`` (clipped skyhook: a variable
damper between --c-min and --c-max that only dissipates; evaluated by simulation) or
``lqr`` (LQG: LQR on the tool's RMS on the floor plus --weight R times the RMS force, both
relative to the passive isolator's, and a Kalman filter on the platform accelerometer,
isolator deflection and joint encoders). --force-limit F tunes the skyhook damping or the
weight so that the RMS force at the design configuration is F newtons.

The design configuration is --config/--q; the controller is evaluated there and at
--samples N - 1 random configurations (or --configs NAMES), fixed (--schedule none),
gain-scheduled on a grid of the joints that matter (grid) or following the stiffness
observer's estimate of the dominant frequency (observer). The floor is ISO 8608
--iso-class at --speed, statistics over the 1-100 Hz band; every RMS is an H2 norm.
--simulate SECONDS runs the nonlinear simulator with the controller in the loop at the
design configuration and prints its RMS beside the linear predictions; with --move-to the
arm moves from the design configuration to that one meanwhile (joint servos following a
C2 trajectory, the arm's inertial forces in the dynamics), the scheduled controller
following it, and the RMS is the vibration part (the run minus the same run on a still
floor) beside the time average of the frozen-pose linear RMS^2 along the path. In the
time domain --schedule observer runs the stiffness observer (the EKF of ``platvib
estimate``) in the loop on a probe torque and the noisy encoder; over the workspace its
tuning is model-based (the model's dominant frequency), as the JSON's info says. The
skyhook reads the platform accelerometer through a leaky integrator
(--skyhook-sensor ideal: the ideal absolute velocity).
"""

from __future__ import annotations

from platvib.cli.common import add_html_arg, add_model_args, emit_json, info, load, warn, write_html

__all__ = ["ratio_words", "register", "run"]


class _RegisteredControllers:
    """``--controller``'s choices: the controller table, read when argparse first asks (it
    loads the control layer, so only ``platvib control`` pays for it)."""

    def _names(self) -> tuple[str, ...]:
        from platvib.apps.control.registry import controller_names

        return controller_names()

    def __contains__(self, name) -> bool:
        return name in self._names()

    def __iter__(self):
        return iter(self._names())


def register(sub) -> None:
    p = sub.add_parser(
        "control",
        help="active isolation: skyhook, semi-active and LQG controllers over the workspace",
        description=__doc__,
    )
    add_model_args(p)
    c = p.add_argument_group("controller")
    c.add_argument(
        "--controller",
        choices=_RegisteredControllers(),
        default="lqr",
        help="default: lqr",
    )
    c.add_argument("--skyhook-damping", type=float, metavar="C", help="skyhook damping [N s/m]")
    c.add_argument(
        "--skyhook-sensor",
        choices=("accelerometer", "ideal"),
        default="accelerometer",
        help="the skyhook's velocity: the platform accelerometer through a leaky integrator "
        "(default) or the ideal absolute velocity",
    )
    c.add_argument("--c-min", type=float, default=0.0, help="semi-active: least damping [N s/m]")
    c.add_argument(
        "--c-max", type=float, default=float("inf"), help="semi-active: largest damping [N s/m]"
    )
    c.add_argument("--weight", type=float, default=1.0, metavar="R", help="LQG force weight")
    c.add_argument(
        "--stroke-weight", type=float, default=0.0, metavar="S", help="LQG stroke weight"
    )
    c.add_argument(
        "--objective",
        choices=("displacement", "acceleration"),
        default="displacement",
        help="the tool figure the LQG minimises (default displacement)",
    )
    c.add_argument("--force-limit", type=float, metavar="F_RMS", help="tune to this RMS force [N]")
    c.add_argument(
        "--discrete",
        action="store_true",
        help="lqr: run the LQG designed in discrete time on the sampled plant (dlqr, a current "
        "estimator) for the sampled figures and --simulate, instead of the continuous one",
    )
    f = p.add_argument_group("floor")
    f.add_argument("--iso-class", default="C", metavar="C", help="ISO 8608 class A-H (default C)")
    f.add_argument("--speed", type=float, default=1.0, metavar="V", help="speed [m/s] (default 1)")
    w = p.add_argument_group("workspace")
    w.add_argument("--samples", type=int, metavar="N", help="N configurations (design + random)")
    w.add_argument("--configs", metavar="NAME,...", help="named configurations")
    w.add_argument("--seed", type=int, default=0, help="seed of --samples and --simulate")
    w.add_argument("--schedule", choices=("none", "grid", "observer"), default="none")
    p.add_argument("--simulate", type=float, metavar="SECONDS", help="closed-loop simulation")
    p.add_argument(
        "--move-to",
        metavar="CONFIG|Q,...",
        help="with --simulate: the arm moves from the design configuration to this one "
        "(a configuration name or joint values) during the simulation (nonlinear)",
    )
    p.add_argument("--plot", metavar="F.png", help="closed-loop transmissibility figure")
    add_html_arg(p)
    p.set_defaults(func=run)


def _configurations(args, spec, q0):
    from platvib.apps.isolation import sample_configurations
    from platvib.errors import ArgumentError

    if args.samples is not None and args.configs:
        raise ArgumentError("give --samples or --configs, not both", field="--samples")
    first = [("design", tuple(q0))]
    if args.configs:
        return first + [(n.strip(), spec.configuration(n.strip())) for n in args.configs.split(",")]
    if args.samples is not None:
        if args.samples < 1:
            raise ArgumentError(f"need >= 1, got {args.samples}", field="--samples")
        if args.samples == 1:
            return first
        return first + sample_configurations(spec, args.samples - 1, seed=args.seed)
    return first


def run(args) -> int:
    from platvib.analysis.excitation import iso8608
    from platvib.apps.control import ControlSettings, Weights, evaluate_workspace

    spec, q0 = load(args)
    settings = ControlSettings(
        controller=args.controller,
        psd=iso8608(args.iso_class, args.speed),
        skyhook_damping=args.skyhook_damping,
        weights=Weights(force=args.weight, stroke=args.stroke_weight, objective=args.objective),
        force_rms=args.force_limit,
        schedule=args.schedule,
        semi_active_range=(args.c_min, args.c_max),
        skyhook_sensor=args.skyhook_sensor,
        discrete=args.discrete,
    )
    configs = _configurations(args, spec, q0)
    result = evaluate_workspace(spec, settings, configs)
    doc = result.to_dict()
    sim_spec = spec
    if args.controller == "passive":  # the best passive isolator, as evaluated
        pd = doc["passive_design"]
        sim_spec = spec.with_isolator(
            stiffness=pd["stiffness"], damping=pd["damping"], damping_ratio=None
        )
    sim = _simulate(args, sim_spec, q0, settings) if args.simulate else None
    if sim is not None:
        doc["simulation"] = sim.to_dict()
        doc["warnings"] += list(getattr(sim, "simulation", sim).warnings)
    if args.plot:
        from platvib.plot.control import control_transmissibility

        control_transmissibility(result, args.plot)
        info(args, f"wrote {args.plot}")
    for text in doc["warnings"]:
        warn(args, text)
    title = f"platvib control: {spec.name}, {args.controller}"
    write_html(args, "simple_report", title, doc, model=spec, q=q0)
    if args.json:
        emit_json(doc)
        return 0
    _print_text(doc)
    return 0


def _target(spec, text: str):
    from platvib.errors import ArgumentError

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        return spec.configuration(text.strip())
    if len(values) != len(spec.joint_names):
        raise ArgumentError(
            f"need {len(spec.joint_names)} joint values, got {len(values)}", field="--move-to"
        )
    return spec.configuration(None, values)


def _simulate(args, spec, q0, settings):
    from platvib.errors import ArgumentError

    if args.move_to or settings.schedule != "none":
        from platvib.apps.control.motion import simulate_moving_arm
        from platvib.apps.control.registry import controller_kind

        if not controller_kind(settings.controller).linear or settings.discrete:
            raise ArgumentError(
                "the moving-arm record takes a continuous linear controller", field="--move-to"
            )
        target = _target(spec, args.move_to) if args.move_to else q0
        return simulate_moving_arm(spec, settings, q0, target, args.simulate, seed=args.seed)
    return _simulate_fixed(args, spec, q0, settings)


def _simulate_fixed(args, spec, q0, settings):
    import dataclasses

    from platvib.analysis.linear import linearize
    from platvib.apps.control import ActivePlant, ClippedSkyhook, design_controller
    from platvib.apps.control.timedomain import sampled_figures, simulate_closed_loop

    core = ActivePlant.from_linear(linearize(spec, q0), settings.actuator)
    shaped = core.shaped(settings.psd, settings.band_hz)
    ctrl = design_controller(core, shaped, settings)
    if settings.controller == "semi-active":
        from platvib.apps.control.semiactive import equivalent_damper

        law = ClippedSkyhook(ctrl.info["skyhook_damping"], *settings.semi_active_range)
        predicted = equivalent_damper(shaped, law).figures  # statistical linearisation
        return simulate_closed_loop(shaped, law, args.simulate, seed=args.seed, predicted=predicted)
    if settings.discrete:
        from platvib.apps.control.discrete import dlqg

        weights = dataclasses.replace(settings.weights, force=ctrl.info["weight"])
        ctrl = dlqg(shaped, weights, ctrl.info["references"])
    predicted = sampled_figures(shaped, ctrl)  # None: the sampled loop is unstable
    return simulate_closed_loop(shaped, ctrl, args.simulate, seed=args.seed, predicted=predicted)


def _row(label: str, fig: dict | None) -> str:
    if fig is None:
        return f"{label:<24} {'unstable':>12}"
    return (
        f"{label:<24} {1e3 * fig['tool_rms_m']:12.4g} {fig['tool_acc_rms_m_s2']:12.4g} "
        f"{fig['force_rms_n']:12.4g} {1e3 * fig['stroke_rms_m']:12.4g}"
    )


def _stability(doc: dict) -> str:
    """The headline's stability: the sampled loop's (the one the controller runs) if any."""
    sampled = doc.get("sampled_loop_stable")
    if sampled is None:
        return "stable everywhere" if doc["closed_loop_stable"] else "UNSTABLE"
    rate = f"the {doc['sample_rate_hz']:g} Hz sample rate"
    if sampled:
        return f"stable everywhere at {rate}"
    if doc["closed_loop_stable"]:
        return f"UNSTABLE at {rate} (only the continuous-time design is stable)"
    return "UNSTABLE"


def ratio_words(passive: float, value: float) -> str:
    """``N x lower than`` / ``N x higher than`` / ``equal to``, true both ways.

    Args:
        passive: The reference figure.
        value: The figure compared with it.
    """
    ratio = passive / value
    if ratio >= 1.005:
        return f"{ratio:.3g} x lower than"
    if ratio <= 1 / 1.005:
        return f"{1 / ratio:.3g} x higher than"
    return "equal (within 0.5 %) to"


def _gain_line(doc: dict) -> str:
    head = doc.get("headline", doc["worst"])
    where = " (run at the sample rate)" if doc.get("headline_loop") == "sampled" else ""
    if not head:
        return f"no worst-case tool RMS{where}: the loop is unstable"
    words = ratio_words(doc["passive_worst"]["tool_rms_m"], head["tool_rms_m"])
    line = f"worst-case tool RMS{where} {words} the best passive isolator's"
    lim = doc.get("actuator_limits")
    if lim and not (lim["force_ok"] and lim["stroke_ok"]):
        broken = []
        if not lim["force_ok"]:
            broken.append(
                f"3 x RMS force {lim['force_3sigma_n']:.4g} N > {lim['force_limit_n']:g} N"
            )
        if not lim["stroke_ok"]:
            broken.append(
                f"3 x RMS stroke {1e3 * lim['stroke_3sigma_m']:.4g} mm > "
                f"{1e3 * lim['stroke_limit_m']:.4g} mm"
            )
        line += "; NOT FEASIBLE with this actuator (" + "; ".join(broken) + ")"
    return line


def _print_text(doc: dict) -> None:
    print(
        f"{doc['controller']} (schedule {doc['schedule']}) on {doc['floor']}, "
        f"{doc['band_hz'][0]:g}-{doc['band_hz'][1]:g} Hz, over {doc['configurations']} "
        f"configurations: {_stability(doc)}"
    )
    print(
        f"{'worst case':<24} {'tool [mm]':>12} {'acc [m/s2]':>12} {'force [N]':>12} "
        f"{'stroke [mm]':>12}"
    )
    print(_row(doc["controller"], doc["worst"]))
    if doc.get("worst_sampled"):
        print(_row("  run at the sample rate", doc["worst_sampled"]))
    pd = doc["passive_design"]
    print(
        _row(f"passive k={pd['stiffness']:.3g} z={pd['damping_ratio']:.2f}", doc["passive_worst"])
    )
    if doc["info"].get("ideal_skyhook_worst"):
        print(_row("  ideal velocity signal", doc["info"]["ideal_skyhook_worst"]))
    print(_gain_line(doc))
    sim = doc.get("simulation")
    if sim:
        print(f"closed-loop {sim['simulation']} simulation over {sim['duration_s']:g} s:")
        print(_row("  time domain", sim["figures"]))
        if sim.get("moving_arm") and sim["rigid_tool_travel_m"] > 0:
            print(f"  the arm moves (tool travel {1e3 * sim['rigid_tool_travel_m']:.4g} mm); "
                  f"vibration = {sim['vibration']}")  # fmt: skip
        elif sim.get("moving_arm"):
            print(f"  the arm holds its pose (no --move-to); vibration = {sim['vibration']}")
        if sim["predicted"]:
            label = (
                "  linear along the path" if sim.get("moving_arm") else "  linear (sampled loop)"
            )
            print(_row(label, sim["predicted"]))
        obs = sim.get("observer")
        if obs:
            print(
                f"  observer on {obs['joint']} (probe {obs['probe_torque_rms_n_m']:.3g} N m RMS): "
                f"final estimate {_num(obs['final_estimate_hz'], '.4g', ' Hz')}, worst "
                f"tracking error {_num(obs['worst_relative_error'], '.3g', ' %', 100)} of the "
                "converged frequency"
            )


def _num(value, spec: str, unit: str, scale: float = 1.0) -> str:
    """A number rounded, with its unit; "none" for a missing one."""
    return "none" if value is None else f"{scale * value:{spec}}{unit}"
