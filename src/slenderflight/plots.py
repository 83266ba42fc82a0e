"""Figures of a flight and of the section modes (presentation only, no physics)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from slenderflight.assembly import Model  # noqa: E402
from slenderflight.results import Trajectory  # noqa: E402


def plain_text(text: str) -> str:
    """``text`` shown as written: a ``$`` would start matplotlib's mathtext (and a lone
    or malformed formula raises when the figure is drawn), so every ``$`` is escaped."""
    return str(text).replace("$", r"\$")


def png_metadata(case=None) -> dict[str, str]:
    """PNG text chunks: the package version and, given a case, its full TOML."""
    from slenderflight.io import case_to_toml
    from slenderflight.output import package_version

    meta = {"Software": f"slenderflight {package_version()}"}
    if case is not None:
        meta["Title"] = str(case.name)
        meta["Description"] = case_to_toml(case)
    return meta


def _save(fig, path: Path, case=None) -> Path:
    try:
        if fig.get_layout_engine() is None:
            fig.tight_layout()
        fig.savefig(path, dpi=120, metadata=png_metadata(case))
    finally:
        plt.close(fig)
    return path


def plot_trajectory(traj: Trajectory, path: Path) -> Path:
    """Altitude versus downrange distance of the joint."""
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(traj.y[:, 0] / 1e3, traj.y[:, 1] / 1e3)
    ax.set_xlabel("downrange X [km]")
    ax.set_ylabel("altitude Y [km]")
    ax.set_title(plain_text(f"{traj.model.case.name}: trajectory ({traj.status.name.lower()})"))
    ax.grid(True, alpha=0.3)
    return _save(fig, path, traj.model.case)


def plot_joint_angle(traj: Trajectory, path: Path) -> Path:
    """Joint angle theta2 - theta1 versus time, with the dead-band limits."""
    d = traj.derived()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(traj.t, np.degrees(d["joint_angle"]), lw=0.8)
    _dead_band(ax, traj.model, horizontal=True)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle theta2 - theta1 [deg]")
    ax.grid(True, alpha=0.3)
    return _save(fig, path, traj.model.case)


def plot_phase_portrait(traj: Trajectory, path: Path) -> Path:
    """Joint angle versus joint rate (the paper's Fig. 6)."""
    d = traj.derived()
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(np.degrees(d["joint_angle"]), np.degrees(d["joint_rate"]), lw=0.5)
    _dead_band(ax, traj.model, horizontal=False)
    ax.set_xlabel("joint angle [deg]")
    ax.set_ylabel("joint rate [deg/s]")
    ax.set_title("joint phase portrait")
    ax.grid(True, alpha=0.3)
    return _save(fig, path, traj.model.case)


def plot_modal_coordinates(traj: Trajectory, path: Path) -> Path:
    """Modal coordinates (tip deflection per mode) versus time."""
    lay = traj.model.layout
    names = lay.coordinate_names()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, ax in enumerate(axes):
        sl = lay.eta(j)
        for i in range(sl.start, sl.stop):
            ax.plot(traj.t, traj.y[:, i] * 1e3, lw=0.6, label=names[i])
        if sl.stop == sl.start:
            ax.text(0.5, 0.5, "rigid section (no modes)", ha="center", transform=ax.transAxes)
        else:
            ax.legend(loc="upper right", fontsize=8)
        ax.set_ylabel(f"section {j + 1} eta [mm]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path, traj.model.case)


def plot_flight(traj: Trajectory, directory: str | Path) -> list[Path]:
    """All flight figures into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectory(traj, directory / "trajectory.png"),
        plot_joint_angle(traj, directory / "joint_angle.png"),
        plot_phase_portrait(traj, directory / "joint_phase.png"),
        plot_modal_coordinates(traj, directory / "modal_coordinates.png"),
    ]


def plot_mode_shapes(model: Model, path: str | Path) -> Path:
    """Cantilever mode shapes of both sections, drawn along the vehicle (joint at 0)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    sides = (-1.0, 1.0)
    for j, modes in enumerate(model.modes):
        x = np.linspace(0.0, modes.length, 200)
        for i, (phi, omega) in enumerate(zip(modes.shape(x), modes.frequencies, strict=True)):
            ax.plot(sides[j] * x, phi, label=f"section {j + 1} mode {i + 1}: {omega:.1f} rad/s")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("position from the joint [m] (aft < 0 < forward)")
    ax.set_ylabel("phi (unit tip deflection)")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return _save(fig, Path(path), model.case)


def _dead_band(ax, model: Model, horizontal: bool) -> None:
    """The joint law's breakpoints (the dead band's edges, a piecewise-linear law's
    stops) as lines of the joint angle."""
    p = model.arrays
    law = model.law(0)
    for b in law.breakpoints(p.joint_tables[0], p.joint_parameters[0]):
        level = np.degrees(b + p.joint_offsets[0])
        (ax.axhline if horizontal else ax.axvline)(level, color="r", lw=0.7, ls="--")


def plot_stability(results: dict, directory: str | Path, case=None) -> list[Path]:
    """Frequency and damping versus speed (the paper's Fig. 3 a/b) and a root locus.

    ``results`` maps a joint-state name ("contact", "slack") to a ``StabilityResult``;
    ``case``, when given, goes into the PNG metadata.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    styles = {"contact": "-", "slack": ":"}
    fig_f, ax_f = plt.subplots(figsize=(7, 4.5))
    fig_d, (ax_r, ax_z) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    fig_l, ax_l = plt.subplots(figsize=(6, 5))
    for name, result in results.items():
        sw = result.sweep
        for b in range(sw.eigenvalues.shape[1]):
            if sw.eigenvalues[0, b].imag < 0:
                continue
            line = ax_f.plot(sw.speeds, sw.frequencies[:, b], styles.get(name, "-"), lw=1)[0]
            color = line.get_color()
            ax_r.plot(
                sw.speeds, sw.eigenvalues[:, b].real, styles.get(name, "-"), lw=1, color=color
            )
            ax_z.plot(sw.speeds, sw.damping_ratios[:, b], styles.get(name, "-"), lw=1, color=color)
        lam = sw.eigenvalues.ravel()
        speed = np.repeat(sw.speeds, sw.eigenvalues.shape[1])
        sc = ax_l.scatter(lam.real, lam.imag, c=speed, s=2, cmap="viridis", label=name)
        for crit in result.critical:
            for ax in (ax_f, ax_r, ax_z):
                ax.axvline(crit.speed, color="r", lw=0.7, ls="--")
    fig_l.colorbar(sc, ax=ax_l, label="speed [m/s]")
    ax_f.set_xlabel("speed U [m/s]")
    ax_f.set_ylabel("frequency |Im lambda| [rad/s]")
    ax_f.set_yscale("symlog", linthresh=10.0)
    ax_f.set_title("frequency vs speed (solid: joint in contact, dotted: slack)")
    ax_r.set_ylabel("Re lambda [1/s]")
    ax_r.set_yscale("symlog", linthresh=1.0)
    ax_z.set_ylabel("damping ratio")
    ax_z.set_ylim(-1.05, 1.05)
    ax_z.set_xlabel("speed U [m/s]")
    ax_l.set_xlabel("Re lambda [1/s]")
    ax_l.set_ylabel("Im lambda [rad/s]")
    ax_l.set_xscale("symlog", linthresh=1.0)
    ax_l.set_yscale("symlog", linthresh=10.0)
    ax_l.set_title("root locus")
    for ax in (ax_f, ax_r, ax_z, ax_l):
        ax.grid(True, alpha=0.3)
    return [
        _save(fig_f, directory / "frequency_vs_speed.png", case),
        _save(fig_d, directory / "damping_vs_speed.png", case),
        _save(fig_l, directory / "root_locus.png", case),
    ]


# ---------------------------------------------------------------- paper reproduction figures
def plot_lift_distribution(case, path: str | Path) -> Path:
    """The lift-slope distribution along the vehicle (the paper's Fig. 2, reconstructed)."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for section, side in zip(case.sections, (-1.0, 1.0), strict=True):
        table = section.lift_slope
        x = np.asarray(table.x)
        ax.fill_between(side * x, table.value, step=None, alpha=0.35)
        ax.plot(side * x, table.value, lw=1.2, label=plain_text(section.name or "section"))
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("position from the joint [m] (tail < 0 < nose)")
    ax.set_ylabel("dC_N/dx per rad [1/m]")
    area = case.aerodynamics.reference_area
    ax.set_title(f"lift-slope distribution, reference area {area:.4g} m^2")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, Path(path), case)


def plot_spring_law(stiffness: float, freeplay_total_deg: dict[str, float], path) -> Path:
    """Joint moment versus joint angle for several dead-band widths (the paper's Fig. 4)."""
    from slenderflight.joints.piecewise import freeplay

    widest = max(freeplay_total_deg.values())
    angle_deg = np.linspace(-(widest + 1.0), widest + 1.0, 801)
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, width in freeplay_total_deg.items():
        half = np.radians(width) / 2.0
        moment = freeplay(stiffness, half).moment(np.radians(angle_deg))
        ax.plot(angle_deg, moment / 1e3, label=label)
    ax.set_xlabel("joint angle theta2 - theta1 [deg]")
    ax.set_ylabel("spring moment [kN m]")
    ax.set_title(f"joint law, K = {stiffness:.3g} N m/rad")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, Path(path))


def plot_trajectory_set(histories: dict[str, dict], path, title: str) -> Path:
    """Several trajectories (altitude vs downrange) on one axis (the paper's Fig. 5)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (1, 1))]
    for k, (label, hist) in enumerate(histories.items()):
        ax.plot(hist["X"] / 1e3, hist["Y"] / 1e3, ls=styles[k % len(styles)], lw=1.2, label=label)
    ax.set_xlabel("downrange X [km]")
    ax.set_ylabel("altitude Y [km]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, Path(path))


def plot_phase_record(
    history: dict, burn_time: float, freeplay_total_deg: float, path, title: str
) -> Path:
    """Joint phase portrait: the whole flight and after burn-out (the paper's Fig. 6)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharex=True, layout="constrained")
    angle = np.degrees(history["joint_angle"])
    rate = np.degrees(history["joint_rate"])
    after = history["t"] >= burn_time
    parts = (("whole flight", slice(None)), (f"after burn-out (t >= {burn_time:g} s)", after))
    for ax, (name, sel) in zip(axes, parts, strict=True):
        ax.plot(angle[sel], rate[sel], lw=0.2, color="0.75", zorder=1)
        sc = ax.scatter(
            angle[sel],
            rate[sel],
            c=history["t"][sel],
            s=0.3,
            cmap="viridis",
            zorder=2,
            vmin=history["t"][0],
            vmax=history["t"][-1],
            rasterized=True,
        )
        ax.plot(angle[sel][:1], rate[sel][:1], "go", ms=4, label="start")
        ax.plot(angle[sel][-1:], rate[sel][-1:], "rs", ms=4, label="end")
        for sign in (-1.0, 1.0):
            ax.axvline(sign * freeplay_total_deg / 2.0, color="r", lw=0.7, ls="--")
        ax.set_title(name)
        ax.set_xlabel("joint angle [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("joint rate [deg/s]")
    axes[0].legend(fontsize=8)
    fig.colorbar(sc, ax=axes, label="time [s]")
    fig.suptitle(title)
    return _save(fig, Path(path))


def plot_table_versus(frame, x: str, columns: dict[str, str], group: str, path, title) -> Path:
    """Ours (lines, one per ``group`` value) against the paper (markers), per column.

    ``columns`` maps a result column to its label; the paper's value is ``paper_<column>``.
    """
    fig, axes = plt.subplots(1, len(columns), figsize=(4.2 * len(columns), 3.8))
    for ax, (col, label) in zip(np.atleast_1d(axes), columns.items(), strict=True):
        for name, part in frame.groupby(group, sort=False):
            part = part.sort_values(x)
            ax.plot(part[x], part[col], "-", marker=".", lw=1, label=f"ours: {name}")
        paper_col = f"paper_{col}"
        first = frame.drop_duplicates(x).sort_values(x)
        if paper_col in frame:
            ax.plot(first[x], first[paper_col], "ks", ms=5, mfc="none", label="paper")
        ax.set_xlabel(x)
        ax.set_ylabel(label)
        ax.set_yscale("log")  # the readings differ by an order of magnitude
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle(title)
    return _save(fig, Path(path))
