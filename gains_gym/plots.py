"""The paper's plots, as PNG files (matplotlib, Agg canvas; no display needed).

* :func:`plot_learning_curves` -- ``{tuner: (seeds, iterations)}`` -> mean with a
  standard-error band per tuner (the paper's simulated results); :func:`draw_learning_curves`
  draws the same on an ``Axes`` of a larger figure;
* :func:`plot_best_guess_history` -- the tuner's best guess per iteration, per gain, in unit
  coordinates, with the operator's ordinal labels (one experiment);
* :func:`plot_phase_portraits`, :func:`plot_torques`, :func:`plot_tuned_vs_untuned` -- one
  episode from its :class:`~robots.trajectory.Trajectory` (:func:`plot_episode` makes all
  that apply);
* :func:`plot_posterior_pairs` -- the tuner's posterior mean over pairs of gains around its
  best guess (heatmaps).

The posterior views ask the tuner for ``tuner.posterior_mean(gains)`` (physical gains
``(n, v)`` -> utility posterior means ``(n,)``; see :func:`posterior_mean_function`);
tuners without a posterior have no posterior plot (the functions return ``None``).

Trajectory ``extra`` entries read here (all optional): ``y_actual`` or ``y_desired``
(``(N, p)`` actual or desired outputs), ``dy_actual`` or ``dy_desired`` (their rates),
``tuned_y`` and ``untuned_y`` (``(N, k)`` errors of the tuned and the not-tuned output
coordinates) or ``tuned_outputs`` (names of the tuned outputs), ``actuator_names`` (``m``
names).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from gains_core.errors import InvalidConfiguration
from gains_core.spaces import GainSpace

__all__ = [
    "mean_and_standard_error",
    "plot_learning_curves",
    "draw_learning_curves",
    "plot_best_guess_history",
    "best_guess_history_figure",
    "gain_colors",
    "LEVEL_COLORS",
    "actuator_names",
    "output_unit",
    "phase_portraits_figure",
    "torques_figure",
    "posterior_pairs_figure",
    "plot_phase_portraits",
    "plot_torques",
    "plot_tuned_vs_untuned",
    "plot_episode",
    "posterior_mean_function",
    "posterior_slices",
    "posterior_pair_grid",
    "plot_posterior_pairs",
]

DPI = 110
#: The ordinal labels' own colours, worst to best (never a gain's colour).
LEVEL_COLORS = ("#b3261e", "#8a8f98", "#1e7d32")


def gain_colors(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` distinct colours, one per gain: tab10 up to 10 gains, else tab20's dark shades
    then its light ones (20 distinct colours; beyond, the viridis map)."""
    if n <= 10:
        return [colormaps["tab10"](k) for k in range(n)]
    if n <= 20:
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [colormaps["tab20"](order[k]) for k in range(n)]
    return [colormaps["viridis"](k / (n - 1)) for k in range(n)]


def _level_colors(n_levels: int) -> list[Any]:
    if n_levels == 3:
        return list(LEVEL_COLORS)
    return [colormaps["RdYlGn"](0.1 + 0.8 * k / max(1, n_levels - 1)) for k in range(n_levels)]


def _with_unit(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _range_label(gain: Any) -> str:
    unit = f" {gain.unit}" if gain.unit else ""
    return f"{gain.name} ({gain.low:.3g}\u2013{gain.high:.3g}{unit})"


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    return path


# ---------------------------------------------------------------------- learning curves
def mean_and_standard_error(curves: Any) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over seeds of ``curves`` ``(seeds, iterations)``.

    NaNs are left out per iteration; the standard error is ``std(ddof=1) / sqrt(n)`` with
    ``n`` the finite values of that iteration (0 where ``n < 2``).

    Raises:
        InvalidConfiguration: ``curves`` is not a non-empty 2-D array.
    """
    y = np.asarray(curves, dtype=float)
    if y.ndim == 1:
        y = y[None]
    if y.ndim != 2 or y.size == 0:
        raise InvalidConfiguration(
            f"Learning curves must be an array (seeds, iterations), got shape {y.shape}."
        )
    finite = np.isfinite(y)
    n = finite.sum(axis=0)
    total = np.where(finite, y, 0.0).sum(axis=0)
    mean = np.divide(total, n, out=np.full(y.shape[1], np.nan), where=n > 0)
    dev = np.where(finite, y - mean, 0.0)
    var = np.divide((dev**2).sum(axis=0), n - 1, out=np.zeros(y.shape[1]), where=n > 1)
    se = np.sqrt(var) / np.sqrt(np.maximum(n, 1))
    return mean, np.where(n > 1, se, 0.0)


def plot_learning_curves(
    curves: Mapping[str, Any],
    path: str | Path,
    *,
    x: Sequence[float] | None = None,
    xlabel: str = "iteration",
    ylabel: str = "true utility of the best guess",
    title: str | None = None,
    optimum: float | None = None,
) -> Path:
    """Mean learning curve with a standard-error band, one line per tuner.

    Args:
        curves: ``{tuner name: array (seeds, iterations)}`` (a 1-D array is one seed).
        path: PNG file to write.
        x: x values ``(iterations,)`` (default ``1..iterations``).
        optimum: draw this value as a dashed line (e.g. 0, the check's best utility).

    Returns:
        ``path``.
    """
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    draw_learning_curves(ax, curves, x=x, optimum=optimum)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def draw_learning_curves(
    ax: Any,
    curves: Mapping[str, Any],
    *,
    x: Sequence[float] | None = None,
    optimum: float | None = None,
    linestyles: Mapping[str, str] | None = None,
) -> None:
    """Draw mean curves with standard-error bands on a matplotlib ``Axes`` (for figures of
    several panels, e.g. one per operator); see :func:`plot_learning_curves`.

    Args:
        linestyles: ``{tuner name: matplotlib line style}`` (default solid).
    """
    if not curves:
        raise InvalidConfiguration("Learning curves need at least one tuner's curves.")
    for name, values in curves.items():
        mean, se = mean_and_standard_error(values)
        xs = np.arange(1, mean.size + 1) if x is None else np.asarray(x, dtype=float)
        if xs.shape != mean.shape:
            raise InvalidConfiguration(
                f"x has {xs.size} values but the curves of {name!r} have {mean.size} iterations."
            )
        seeds = np.atleast_2d(np.asarray(values)).shape[0]
        style = (linestyles or {}).get(name, "-")
        (line,) = ax.plot(xs, mean, style, label=f"{name} (n={seeds})", linewidth=1.8)
        ax.fill_between(xs, mean - se, mean + se, color=line.get_color(), alpha=0.25, linewidth=0)
    if optimum is not None:
        ax.axhline(optimum, color="0.3", linestyle="--", linewidth=1, label="optimum")
    ax.grid(alpha=0.3)


def plot_best_guess_history(
    best: Any,
    space: GainSpace,
    path: str | Path,
    *,
    levels: Sequence[float | None] | None = None,
    n_levels: int = 3,
    title: str | None = None,
) -> Path:
    """The best guess after each iteration, per gain in unit coordinates (0 = low bound,
    1 = high bound; the legend gives each gain's physical bounds and unit), and the ordinal
    label of each episode below (see :func:`best_guess_history_figure`).

    Args:
        best: best guesses ``(iterations, v)`` in physical units.
        levels: the ordinal label of each iteration's episode (``None`` where absent).
    """
    fig = best_guess_history_figure(best, space, levels=levels, n_levels=n_levels, title=title)
    return _save(fig, path)


def best_guess_history_figure(
    best: Any,
    space: GainSpace,
    *,
    levels: Sequence[float | None] | None = None,
    n_levels: int = 3,
    title: str | None = None,
) -> Figure:
    """The figure of :func:`plot_best_guess_history`: one distinct colour per gain
    (:func:`gain_colors`), integer iteration ticks, the labels in their own colours
    (:data:`LEVEL_COLORS`) with a legend."""
    b = np.asarray(best, dtype=float)
    if b.ndim != 2 or b.shape[1] != space.dim:
        raise InvalidConfiguration(f"best must be (iterations, {space.dim}), got {b.shape}.")
    xs = np.arange(1, b.shape[0] + 1)
    rows = 2 if levels is not None else 1
    fig = Figure(figsize=(7.6, 4.2 if rows == 1 else 5.6))
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False, height_ratios=[3, 1][:rows])[:, 0]
    unit = space.to_unit(b)
    colors = gain_colors(space.dim)
    for k, gain in enumerate(space.gains):
        axes[0].step(
            xs, unit[:, k], where="post", label=_range_label(gain), color=colors[k], linewidth=1.5
        )
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].set_ylabel("best guess\n(0 = lower, 1 = upper bound)")
    axes[0].legend(
        loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="x-small", title="gain (bounds)"
    )
    axes[0].grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    if levels is not None:
        lv = np.array([np.nan if v is None else float(v) for v in levels])
        names = ["very bad", "neutral", "very good"] if n_levels == 3 else None
        names = names or [f"level {k}" for k in range(1, n_levels + 1)]
        level_colors = _level_colors(n_levels)
        for k in range(1, n_levels + 1):
            at = lv == k
            axes[1].scatter(
                xs[: lv.size][at], lv[at], s=22, color=level_colors[k - 1], label=names[k - 1]
            )
        axes[1].set_yticks(range(1, n_levels + 1), names)
        axes[1].set_ylim(0.5, n_levels + 0.5)
        axes[1].set_ylabel("your label")
        axes[1].legend(
            loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="x-small", title="label"
        )
        axes[1].grid(alpha=0.3)
    axes[-1].set_xlabel("iteration")
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------- one episode
def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 3) if n > 1 else 1
    return int(np.ceil(n / cols)), cols


def output_unit(name: str) -> str:
    """The unit of an output by its name: lengths and positions in metres, angles (the
    rest: joint angles, pelvis roll and pitch, leg angles) in radians."""
    return "m" if any(w in name for w in ("length", "height", "position")) else "rad"


_AMBER_OUTPUTS = ("stance_knee", "stance_hip", "swing_hip", "swing_knee")


def actuator_names(traj: Any, m: int) -> list[str]:
    """The joint driven by each of the ``m`` actuators: ``extra["actuator_names"]`` where the
    trajectory carries them, else AMBER's (4 actuators; ``robots.amber.model``) or Cassie's
    (10; ``robots.cassie.constants``) joints in actuator order, else ``actuator k``."""
    extra = getattr(traj, "extra", {}) or {}
    if "actuator_names" in extra:
        return [str(n) for n in extra["actuator_names"]]
    outputs = tuple(getattr(traj, "output_names", ()))
    if m == 4 and outputs == _AMBER_OUTPUTS:
        legs = ("left", "right")
        return [f"{leg} {j}" for leg in legs for j in ("hip", "knee")]
    if m == 10 and "pelvis_roll" in outputs:
        from robots.cassie.constants import LEGS, MOTOR_JOINTS

        return [f"{leg} {j.replace('_', ' ')}" for leg in LEGS for j in MOTOR_JOINTS]
    return [f"actuator {k + 1}" for k in range(m)]


def plot_phase_portraits(traj: Any, path: str | Path, *, title: str | None = None) -> Path:
    """Phase portraits of an episode's outputs, one panel per output (see
    :func:`phase_portraits_figure`)."""
    return _save(phase_portraits_figure(traj, title=title), path)


def phase_portraits_figure(traj: Any, *, title: str | None = None) -> Figure:
    """Phase portraits of an episode's outputs, one panel per output, with units
    (:func:`output_unit`: rad and rad/s, or m and m/s).

    With ``extra["y_actual"]`` or ``extra["y_desired"]`` (and their rates ``dy_actual`` or
    ``dy_desired``; the other one follows from the error), actual and desired outputs are
    drawn over each other (position vs rate; without rates, both against time). Otherwise
    the output error ``y = y_a - y_d`` is drawn against its rate ``dy``, the portrait
    converging to the origin.
    """
    names = list(traj.output_names)
    rows, cols = _grid(len(names))
    fig = Figure(figsize=(3.3 * cols, 2.8 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    extra = getattr(traj, "extra", {}) or {}
    ya, yd = extra.get("y_actual"), extra.get("y_desired")
    dya, dyd = extra.get("dy_actual"), extra.get("dy_desired")
    # One of actual and desired gives the other through the error y = y_a - y_d.
    if ya is not None and yd is None:
        yd = np.asarray(ya) - np.asarray(traj.y)
    if yd is not None and ya is None:
        ya = np.asarray(yd) + np.asarray(traj.y)
    if dya is not None and dyd is None:
        dyd = np.asarray(dya) - np.asarray(traj.dy)
    if dyd is not None and dya is None:
        dya = np.asarray(dyd) + np.asarray(traj.dy)
    for k, name in enumerate(names):
        ax = axes[k]
        unit = output_unit(name)
        if ya is not None and yd is not None:
            ya_k, yd_k = np.asarray(ya)[:, k], np.asarray(yd)[:, k]
            if dya is not None and dyd is not None:
                ax.plot(ya_k, np.asarray(dya)[:, k], label="actual", linewidth=1.2)
                ax.plot(yd_k, np.asarray(dyd)[:, k], "--", label="desired", linewidth=1.2)
                ax.set_xlabel(f"{name} [{unit}]")
                ax.set_ylabel(f"d/dt {name} [{unit}/s]")
            else:
                ax.plot(traj.t, ya_k, label="actual", linewidth=1.2)
                ax.plot(traj.t, yd_k, "--", label="desired", linewidth=1.2)
                ax.set_xlabel("time [s]")
                ax.set_ylabel(f"{name} [{unit}]")
            if k == 0:
                ax.legend(fontsize="x-small")
        else:
            ax.plot(np.asarray(traj.y)[:, k], np.asarray(traj.dy)[:, k], linewidth=1.0)
            ax.plot([0], [0], "k+", markersize=8)
            ax.set_xlabel(f"error [{unit}]")
            ax.set_ylabel(f"error rate [{unit}/s]")
        ax.set_title(name.replace("_", " "), fontsize="small")
        ax.grid(alpha=0.3)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    fig.suptitle(title or "Phase portraits of the outputs")
    fig.tight_layout()
    return fig


def plot_torques(traj: Any, path: str | Path, *, title: str | None = None) -> Path:
    """Commanded torques per joint over time (see :func:`torques_figure`)."""
    return _save(torques_figure(traj, title=title), path)


def torques_figure(traj: Any, *, title: str | None = None) -> Figure:
    """Commanded torques ``u`` and the gait's feed-forward ``u_ff`` per actuator over time,
    each panel named by its joint (:func:`actuator_names`), with the labelled torque limits
    (``±limit N m``) and the foot strikes."""
    u = np.atleast_2d(np.asarray(traj.u, dtype=float))
    uff = np.atleast_2d(np.asarray(traj.u_ff, dtype=float))
    m = u.shape[1]
    names = actuator_names(traj, m)
    limit = np.broadcast_to(np.asarray(traj.torque_limit, dtype=float), (m,))
    rows, cols = _grid(m)
    fig = Figure(figsize=(3.6 * cols, 2.6 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False, sharex=True).ravel())
    for k in range(m):
        ax = axes[k]
        ax.plot(traj.t, u[:, k], label="u (commanded)", linewidth=1.0)
        if uff.shape == u.shape and np.isfinite(uff[:, k]).any():
            ax.plot(traj.t, uff[:, k], "--", label="u_ff (feed-forward)", linewidth=1.0)
        if np.isfinite(limit[k]):
            ax.axhline(
                limit[k],
                color="#b3261e",
                linestyle=":",
                linewidth=1.0,
                label=f"limit \u00b1{limit[k]:.3g} N m",
            )
            ax.axhline(-limit[k], color="#b3261e", linestyle=":", linewidth=1.0)
        for n_impact, t_impact in enumerate(np.asarray(traj.impacts, dtype=float)):
            ax.axvline(
                t_impact,
                color="0.8",
                linewidth=0.6,
                zorder=0,
                label="foot strike" if n_impact == 0 else None,
            )
        ax.set_title(names[k], fontsize="small")
        ax.set_ylabel("torque [N m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="xx-small", loc="upper right")
    for ax in axes[m:]:
        ax.set_visible(False)
    for k in range(max(0, m - cols), m):  # the lowest panel of each column
        axes[k].set_xlabel("time [s]")
        axes[k].xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(title or "Commanded and feed-forward joint torques")
    fig.tight_layout()
    return fig


def _tuned_split(traj: Any) -> tuple[np.ndarray, np.ndarray] | None:
    extra = getattr(traj, "extra", {}) or {}
    if "tuned_y" in extra and "untuned_y" in extra:
        return np.atleast_2d(np.asarray(extra["tuned_y"])), np.atleast_2d(
            np.asarray(extra["untuned_y"])
        )
    tuned = extra.get("tuned_outputs")
    if tuned is None:
        return None
    names = list(traj.output_names)
    mask = np.array([n in set(tuned) for n in names])
    y, dy = np.asarray(traj.y), np.asarray(traj.dy)
    if not mask.any() or mask.all():
        return None
    # eta = (y, dy) per part, as the paper's eta_t / eta_nt.
    return np.hstack([y[:, mask], dy[:, mask]]), np.hstack([y[:, ~mask], dy[:, ~mask]])


def plot_tuned_vs_untuned(traj: Any, path: str | Path, *, title: str | None = None) -> Path | None:
    """Output error of the tuned coordinates ``eta_t`` (left) and the not-tuned ones
    ``eta_nt`` (right) over time (the paper's Cassie figure).

    Returns:
        ``path``, or ``None`` when the trajectory does not say which outputs are tuned.
    """
    split = _tuned_split(traj)
    if split is None:
        return None
    fig = Figure(figsize=(9.0, 3.2))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, eta, name in zip(
        axes, split, ("tuned  $\\eta_t$", "not tuned  $\\eta_{nt}$"), strict=True
    ):
        ax.plot(traj.t, eta, linewidth=0.8)
        ax.plot(traj.t, np.linalg.norm(eta, axis=1), "k", linewidth=1.4, label="norm")
        ax.set_title(name)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small")
    axes[0].set_ylabel("output error")
    fig.suptitle(title or "Output error: tuned vs not tuned")
    fig.tight_layout()
    return _save(fig, path)


def plot_episode(traj: Any, folder: str | Path, *, prefix: str = "episode") -> dict[str, Path]:
    """Every episode plot that applies to ``traj``, as ``{name: path}`` in ``folder``."""
    folder = Path(folder)
    out = {
        "phase_portraits": plot_phase_portraits(traj, folder / f"{prefix}_phase_portraits.png"),
        "torques": plot_torques(traj, folder / f"{prefix}_torques.png"),
    }
    tuned = plot_tuned_vs_untuned(traj, folder / f"{prefix}_tuned_vs_untuned.png")
    if tuned is not None:
        out["tuned_vs_untuned"] = tuned
    return out


# ---------------------------------------------------------------------- the posterior
def posterior_mean_function(tuner: Any) -> Any:
    """``f(gains (n, v)) -> (n,)``, the tuner's utility posterior mean
    (``tuner.posterior_mean``, which the GP tuners have), or ``None``."""
    mean = getattr(tuner, "posterior_mean", None)
    return mean if callable(mean) else None


def _posterior_mean(tuner: Any, gains: np.ndarray) -> np.ndarray | None:
    mean = posterior_mean_function(tuner)
    if mean is None:
        return None
    values = np.asarray(mean(np.asarray(gains, dtype=float)), dtype=float).reshape(-1)
    if values.shape != (len(gains),):
        raise InvalidConfiguration(
            f"{type(tuner).__name__}.posterior_mean returned shape {values.shape} for "
            f"{len(gains)} gain vectors; it must return one mean per row."
        )
    return values


def posterior_slices(tuner: Any, best: Any) -> dict[str, Any] | None:
    """The posterior mean along each gain's grid, the other gains held at ``best``.

    Returns:
        ``{"best": [...], "gains": [{"name", "values": [...], "mean": [...]}, ...]}``, or
        ``None`` when the tuner has no ``posterior_mean``.
    """
    if posterior_mean_function(tuner) is None:
        return None
    space: GainSpace = tuner.space
    center = space.validate(best)
    rows, spans = [], []
    for k in range(space.dim):
        grid = space.grid(k)
        block = np.repeat(center[None], grid.size, axis=0)
        block[:, k] = grid
        rows.append(block)
        spans.append(grid)
    means = _posterior_mean(tuner, np.vstack(rows))
    out, start = [], 0
    for name, grid in zip(space.names, spans, strict=True):
        out.append(
            {
                "name": name,
                "values": grid.tolist(),
                "mean": means[start : start + grid.size].tolist(),
            }
        )
        start += grid.size
    return {"best": center.tolist(), "gains": out}


def posterior_pair_grid(
    tuner: Any, best: Any, i: int, j: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Posterior mean over the grid of gains ``i`` x ``j``, the others held at ``best``.

    Returns:
        ``(values_i (d_i,), values_j (d_j,), mean (d_i, d_j))``, or ``None`` when the tuner
        has no ``posterior_mean``.
    """
    if posterior_mean_function(tuner) is None:
        return None
    space: GainSpace = tuner.space
    center = space.validate(best)
    gi, gj = space.grid(i), space.grid(j)
    block = np.repeat(center[None], gi.size * gj.size, axis=0)
    block[:, i] = np.repeat(gi, gj.size)
    block[:, j] = np.tile(gj, gi.size)
    mean = _posterior_mean(tuner, block)
    return gi, gj, mean.reshape(gi.size, gj.size)


def plot_posterior_pairs(
    tuner: Any,
    best: Any,
    path: str | Path,
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    max_pairs: int = 6,
) -> Path | None:
    """Heatmaps of the posterior mean over pairs of gains around the best guess (see
    :func:`posterior_pairs_figure`).

    Returns:
        ``path``, or ``None`` when there is no figure (see :func:`posterior_pairs_figure`).
    """
    fig = posterior_pairs_figure(tuner, best, pairs=pairs, max_pairs=max_pairs)
    return None if fig is None else _save(fig, path)


def posterior_pairs_figure(
    tuner: Any,
    best: Any,
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    max_pairs: int = 6,
) -> Figure | None:
    """Heatmaps of the posterior mean over pairs of gains around the best guess: one colour
    scale for every panel, one labelled colour bar, the gains on physical axes (their grid
    values, with units).

    Args:
        pairs: gain positions to pair (default: consecutive pairs (0, 1), (2, 3), ..., then
            others, up to ``max_pairs``).

    Returns:
        The figure, or ``None`` when the tuner has no ``posterior_mean`` or there is no
        pair of gains (a space of one gain).
    """
    if posterior_mean_function(tuner) is None:
        return None
    space: GainSpace = tuner.space
    if pairs is None:
        chosen = [(k, k + 1) for k in range(0, space.dim - 1, 2)]
        chosen += [p for p in combinations(range(space.dim), 2) if p not in chosen]
        pairs = chosen[:max_pairs]
    pairs = list(pairs)
    if not pairs:  # a space of one gain has no pair to show
        return None
    center = space.validate(best)
    grids = [posterior_pair_grid(tuner, center, i, j) for i, j in pairs]
    means = np.concatenate([g[2].ravel() for g in grids]) if grids else np.zeros(1)
    finite = means[np.isfinite(means)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1e-12)
    rows, cols = _grid(len(pairs))
    fig = Figure(figsize=(3.4 * cols + 0.9, 3.1 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    image = None
    for ax, (i, j), (gi, gj, mean) in zip(axes[: len(pairs)], pairs, grids, strict=True):
        image = ax.imshow(
            mean.T,
            origin="lower",
            aspect="auto",
            cmap="viridis",
            norm=norm,
            extent=(-0.5, gi.size - 0.5, -0.5, gj.size - 0.5),
        )
        ax.set_xticks(range(gi.size), [f"{v:.3g}" for v in gi], fontsize="x-small")
        ax.set_yticks(range(gj.size), [f"{v:.3g}" for v in gj], fontsize="x-small")
        bi = int(np.argmin(np.abs(gi - center[i])))
        bj = int(np.argmin(np.abs(gj - center[j])))
        ax.plot([bi], [bj], "r*", markersize=10, label="best guess")
        gains = space.gains
        ax.set_xlabel(_with_unit(gains[i].name, gains[i].unit), fontsize="small")
        ax.set_ylabel(_with_unit(gains[j].name, gains[j].unit), fontsize="small")
    for ax in axes[len(pairs) :]:
        ax.set_visible(False)
    if image is not None:
        bar = fig.colorbar(image, ax=list(axes[: len(pairs)]), shrink=0.9)
        bar.set_label("posterior mean utility")
    fig.suptitle("Posterior mean utility around the best guess (red star)")
    return fig
