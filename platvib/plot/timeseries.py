"""Time-domain figures: a simulated time history; a sinestream estimate beside the analytic one."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from platvib.plot._base import figure, save

__all__ = [
    "closed_loop_history",
    "moving_arm_history",
    "sinestream_check",
    "time_history",
]


def sinestream_check(analytic, estimate, *, path=None, title: str | None = None):
    """Analytic response (lines) and sinestream estimate (markers), with the harmonic distortion.

    Args:
        analytic: :class:`platvib.analysis.frf.FrequencyResponse` on the estimate's grid.
        estimate: :class:`platvib.apps.simulate.SinestreamResult`.
        path: PNG file to write (the figure is closed), or None to return it open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    cols = len(estimate.outputs)
    fig, axes = figure(3, cols, size=(5.5 * cols, 9.0), sharex=True)
    freq = estimate.frequency_hz
    # the analytic curve on its drawing grid (densified around the modes), not only through
    # the few sinestream frequencies
    drawn = analytic.drawing() if getattr(analytic, "exact", None) is not None else analytic
    for c, name in enumerate(estimate.outputs):
        ha = analytic.response[analytic._index(name)]
        hd = drawn.response[drawn._index(name)]
        hs = estimate.response[c]
        unit = estimate.units[c]
        ax_m, ax_p, ax_h = axes[0, c], axes[1, c], axes[2, c]
        with np.errstate(divide="ignore"):
            ax_m.semilogx(
                drawn.frequency_hz, 20 * np.log10(np.abs(hd)), "-", color="C0", label="analytic"
            )
            db_s = 20 * np.log10(np.abs(hs))
            ax_m.semilogx(freq, db_s, "o", ms=3.5, mfc="none", color="C1", label="sinestream")
        ph_d = np.degrees(np.unwrap(np.angle(hd)))
        # the exact phase at the sinestream frequencies, on the drawn curve's branch
        ph_a = np.degrees(np.angle(ha))
        ph_a += 360.0 * np.round((np.interp(freq, drawn.frequency_hz, ph_d) - ph_a) / 360.0)
        ph_s = ph_a + np.degrees(np.angle(hs / ha))
        ax_p.semilogx(drawn.frequency_hz, ph_d, "-", color="C0", label="analytic")
        ax_p.semilogx(freq, ph_s, "o", ms=3.5, mfc="none", color="C1", label="sinestream")
        for k in range(estimate.harmonics.shape[2]):
            ax_h.loglog(
                freq,
                np.maximum(estimate.harmonics[c, :, k], 1e-12),
                ".-",
                lw=0.8,
                label=f"harmonic {k + 2} / first",
            )
        ax_m.set_title(f"{estimate.input_name} -> {name}")
        ax_m.set_ylabel(f"magnitude [dB re 1 {unit}]")
        ax_p.set_ylabel("phase [deg]")
        ax_h.set_ylabel("harmonic ratio [-]")
        ax_h.set_xlabel("frequency [Hz]")
        for ax in (ax_m, ax_p, ax_h):
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(loc="best", fontsize="small")
    if title:
        fig.suptitle(f"{title} (input amplitude {estimate.amplitude_m:g} m)")
    fig.tight_layout()
    save(fig, path)
    return fig


def time_history(
    simulation,
    outputs: Sequence[str] | None = None,
    *,
    path=None,
    title: str | None = None,
    units: Sequence[str] | None = None,
):
    """Input and outputs of a :class:`platvib.apps.simulate.Simulation` over time.

    Args:
        simulation: The time history.
        outputs: Output names to draw (default all).
        path: PNG file to write, or None to return the figure open.
        title: Figure title.
        units: Unit label per output (default ``m or rad``).
    """
    names = list(outputs) if outputs is not None else list(simulation.outputs)
    fig, axes = figure(len(names) + 1, 1, size=(8.0, 2.2 * (len(names) + 1)), sharex=True)
    t = simulation.time_s
    axes[0, 0].plot(t, simulation.input[:, 0] * 1e3, color="k", lw=0.8, label="input x")
    axes[0, 0].set_ylabel("input [mm]")
    for i, name in enumerate(names):
        ax = axes[i + 1, 0]
        unit = units[i] if units is not None else "m or rad"
        ax.plot(t, simulation.outputs[name], lw=0.8, color=f"C{i}", label=name)
        ax.set_ylabel(f"{name} [{unit}]")
    axes[-1, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    kind = "linear" if simulation.linear else "nonlinear"
    axes[0, 0].set_title(title or f"simulated time history ({kind} dynamics)")
    fig.tight_layout()
    save(fig, path)
    return fig


def closed_loop_history(sim, path=None, *, title: str | None = None, window_s=None):
    """A closed-loop time history: ground, tool, actuator force and stroke.

    Args:
        sim: :class:`platvib.apps.control.timedomain.ClosedLoopSimulation`.
        path: PNG file to write, or None to return the figure open.
        title: Figure title.
        window_s: ``(t0, t1)`` to draw [s] (default the whole record).

    Returns:
        The matplotlib figure.
    """
    t = sim.time_s
    sel = np.ones(t.size, bool) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
    fig, axes = figure(3, 1, size=(9.0, 7.5), sharex=True)
    ax = axes[:, 0]
    ax[0].plot(t[sel], 1e3 * sim.ground_m[sel], color="0.5", lw=0.8, label="ground")
    ax[0].plot(t[sel], 1e3 * sim.tool_m[sel], color="C1", lw=0.9, label="tool ee_z")
    ax[0].set_ylabel("displacement [mm]")
    ax[1].plot(t[sel], sim.force_n[sel], lw=0.8)
    ax[1].set_ylabel("actuator force [N]")
    ax[2].plot(t[sel], 1e3 * sim.stroke_m[sel], lw=0.8, color="C2")
    ax[2].set_ylabel("stroke [mm]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(loc="upper right")
    f = sim.figures
    ax[0].set_title(
        title
        or f"closed loop ({'linear' if sim.linear else 'nonlinear'}): tool RMS "
        f"{1e3 * f.tool_rms_m:.3g} mm, force RMS {f.force_rms_n:.3g} N"
        + (f", saturated {100 * sim.saturated_fraction:.2g} %" if sim.saturated_fraction else ""),
        fontsize=10,
    )
    save(fig, path)
    return fig


def moving_arm_history(moving, path=None, *, title: str | None = None):
    """The closed loop while the arm moves: the tool's path, its vibration, the force and
    (observer schedule) the observer's estimate.

    Args:
        moving: :class:`platvib.apps.control.motion.MovingArmSimulation`.
        path: PNG file to write, or None to return the figure open.
        title: Figure title.

    Returns:
        The matplotlib figure.
    """
    sim = moving.simulation
    t = sim.time_s
    obs = moving.observer
    rows = 4 if obs else 3
    fig, axes = figure(rows, 1, size=(9.0, 2.3 * rows + 0.6), sharex=True)
    ax = axes[:, 0]
    ax[0].plot(t, 1e3 * moving.tool_rigid_m, color="0.5", lw=1.2, label="rigid-body path")
    ax[0].plot(t, 1e3 * moving.tool_total_m, color="C1", lw=0.7, label="tool ee_z")
    ax[0].set_ylabel("tool ee_z [mm]")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(t, 1e3 * sim.ground_m, color="0.6", lw=0.7, label="ground")
    ax[1].plot(t, 1e3 * sim.tool_m, color="C3", lw=0.7, label="tool vibration")
    ax[1].axvline(sim.settle_s, color="k", lw=0.6, ls=":")
    ax[1].set_ylabel("displacement [mm]")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[2].plot(t, sim.force_n, lw=0.7)
    ax[2].set_ylabel("actuator force [N]")
    if obs:
        seg = obs["segments"]
        est = [np.nan if r["estimate_hz"] is None else r["estimate_hz"] for r in seg]
        ax[3].step([r["start_s"] for r in seg], est, where="post", label="observer (EKF)")
        ax[3].plot(
            [r["start_s"] for r in seg],
            [r["converged_value_at_start_hz"] for r in seg],
            "k.",
            label="its converged value at the pose",
        )
        ax[3].set_ylabel(f"{obs['joint']} frequency [Hz]")
        ax[3].legend(loc="best", fontsize=8)
    ax[-1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    f, p = sim.figures, moving.predicted
    text = f"vibration RMS {1e3 * f.tool_rms_m:.3g} mm"
    if p is not None:
        text += f" (linear along the path {1e3 * p.tool_rms_m:.3g} mm)"
    kind = "frozen-time linear" if moving.linear else "nonlinear"
    ax[0].set_title(title or f"moving arm, {kind}, schedule {moving.schedule}: {text}", fontsize=10)
    save(fig, path)
    return fig
