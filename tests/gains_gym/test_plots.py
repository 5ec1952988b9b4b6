"""The paper's plots: numbers behind them, and PNG files that open."""

import numpy as np
import pytest
from matplotlib.image import imread

from gains_core.errors import InvalidConfiguration
from gains_core.feedback import Feedback, OrdinalLabel
from gains_core.spaces import amber_space
from gains_gym import plots as P
from robots.trajectory import Trajectory
from tuners import make_tuner


def _png(path):
    image = imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert image[..., :3].std() > 0.01  # not blank
    return image


def test_mean_and_standard_error():
    y = np.array([[1.0, 2.0, np.nan], [3.0, 6.0, 5.0], [5.0, 10.0, np.nan]])
    mean, se = P.mean_and_standard_error(y)
    assert mean == pytest.approx([3.0, 6.0, 5.0])
    assert se[0] == pytest.approx(np.std([1, 3, 5], ddof=1) / np.sqrt(3))
    assert se[1] == pytest.approx(np.std([2, 6, 10], ddof=1) / np.sqrt(3))
    assert se[2] == 0.0  # one finite seed: no band
    m1, s1 = P.mean_and_standard_error([1.0, 2.0])
    assert m1.tolist() == [1.0, 2.0] and s1.tolist() == [0.0, 0.0]
    with pytest.raises(InvalidConfiguration):
        P.mean_and_standard_error(np.zeros((2, 2, 2)))


def test_learning_curves_png(tmp_path):
    rng = np.random.default_rng(0)
    curves = {
        "ordinal": -np.exp(-np.arange(30) / 8)[None] + 0.05 * rng.standard_normal((10, 30)),
        "random": -0.8 + 0.05 * rng.standard_normal((10, 30)),
    }
    path = P.plot_learning_curves(curves, tmp_path / "sub" / "curves.png", optimum=0.0, title="t")
    assert path == tmp_path / "sub" / "curves.png"
    _png(path)
    with pytest.raises(InvalidConfiguration, match="x has"):
        P.plot_learning_curves(curves, tmp_path / "x.png", x=np.arange(5))
    with pytest.raises(InvalidConfiguration):
        P.plot_learning_curves({}, tmp_path / "y.png")
    # On the panels of a larger figure, with line styles.
    from matplotlib.figure import Figure

    fig = Figure()
    axes = fig.subplots(1, 2)
    for ax in axes:
        P.draw_learning_curves(ax, curves, linestyles={"random": "--"})
    lines = axes[1].get_lines()
    assert [line.get_linestyle() for line in lines] == ["-", "--"]
    mean, _ = P.mean_and_standard_error(curves["ordinal"])
    assert lines[0].get_ydata() == pytest.approx(mean)


def test_best_guess_history_png(tmp_path):
    space = amber_space()
    best = space.index_to_value(
        np.stack([np.minimum(np.arange(6) * 0 + k, space.levels - 1) for k in range(5)])
    )
    _png(P.plot_best_guess_history(best, space, tmp_path / "b.png", levels=[1, 2, None, 3, 3]))
    with pytest.raises(InvalidConfiguration):
        P.plot_best_guess_history(best[:, :3], space, tmp_path / "c.png")


def _trajectory(extra=None):
    t = np.linspace(0, 2, 400)
    p, m = 4, 4
    y = 0.1 * np.exp(-t)[:, None] * np.cos(5 * t[:, None] + np.arange(p))
    dy = np.gradient(y, t, axis=0)
    u = 10 * np.sin(3 * t[:, None] + np.arange(m))
    return Trajectory(
        t=t, q=np.zeros((400, 7)), v=np.zeros((400, 7)), u=u, u_ff=0.8 * u, y=y, dy=dy,
        V=np.zeros(400), Vdot=np.zeros(400), qp_ok=np.ones(400, bool), stance=np.zeros(400, int),
        base=np.zeros((400, 3)), joint_velocity=np.zeros((400, m)),
        impacts=np.array([0.5, 1.0, 1.5]), impact_velocity=np.ones(3),
        output_names=("sk", "sh", "nsh", "nsk"), torque_limit=np.full(m, 22.0), total_mass=21.6,
        extra=extra or {},
    )  # fmt: skip


def test_episode_plots(tmp_path):
    traj = _trajectory()
    files = P.plot_episode(traj, tmp_path, prefix="ep")
    assert set(files) == {"phase_portraits", "torques"}  # nothing says which outputs are tuned
    for path in files.values():
        _png(path)
    assert P.plot_tuned_vs_untuned(traj, tmp_path / "none.png") is None
    ya = 0.3 + traj.y
    with_outputs = _trajectory(
        {"y_actual": ya, "y_desired": ya - traj.y, "tuned_outputs": ("sk", "sh")}
    )
    files = P.plot_episode(with_outputs, tmp_path, prefix="ep2")
    assert set(files) == {"phase_portraits", "torques", "tuned_vs_untuned"}
    _png(files["tuned_vs_untuned"])
    split = _trajectory({"tuned_y": traj.y[:, :2], "untuned_y": traj.y[:, 2:]})
    _png(P.plot_tuned_vs_untuned(split, tmp_path / "split.png"))


class QuadraticPosterior:
    """A tuner whose posterior mean is known: ``-||u(x) - u(c)||^2`` in unit coordinates."""

    def __init__(self, space, center):
        self.space = space
        self.center = np.asarray(center, dtype=float)

    def posterior_mean(self, gains):
        diff = self.space.to_unit(gains) - self.space.to_unit(self.center)
        return -np.sum(diff**2, axis=1)


def test_posterior_views_follow_the_tuner(tmp_path):
    space = amber_space()
    center = space.index_to_value([3, 0, 4, 1, 2, 2])
    tuner = QuadraticPosterior(space, center)
    best = space.index_to_value([1, 1, 1, 1, 1, 1])
    slices = P.posterior_slices(tuner, best)
    assert slices["best"] == pytest.approx(best.tolist())
    for k, entry in enumerate(slices["gains"]):
        assert entry["name"] == space.names[k] and entry["values"] == pytest.approx(
            space.grid(k).tolist()
        )
        assert int(np.argmax(entry["mean"])) == [3, 0, 4, 1, 2, 2][k]
    gi, gj, mean = P.posterior_pair_grid(tuner, best, 0, 2)
    assert mean.shape == (4, 5) and np.unravel_index(np.argmax(mean), mean.shape) == (3, 4)
    _png(P.plot_posterior_pairs(tuner, best, tmp_path / "pairs.png"))
    # The project's GP tuners have one too.
    ordinal = make_tuner("ordinal", space, seed=0)
    for gains in (best, center):
        ordinal.tell(
            Feedback(tuple(gains), ordinal=OrdinalLabel(tuple(gains), 3 if gains is center else 1))
        )
    slices = P.posterior_slices(ordinal, best)
    means = np.concatenate([g["mean"] for g in slices["gains"]])
    assert means.shape == (int(space.levels.sum()),) and np.all(np.isfinite(means))
    assert np.ptp(means) > 0
    # A tuner without a posterior: no view, no file.
    random = make_tuner("random", space, seed=0)
    assert P.posterior_slices(random, best) is None
    assert P.plot_posterior_pairs(random, best, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_a_posterior_of_the_wrong_shape_is_refused():
    space = amber_space()

    class Broken:
        def __init__(self):
            self.space = space

        def posterior_mean(self, gains):
            return np.zeros(3)

    with pytest.raises(InvalidConfiguration, match="one mean per row"):
        P.posterior_slices(Broken(), space.low)


# ---------------------------------------------------------------------- a paper's figures
def _cassie_like_space():
    from gains_core.spaces import Gain, GainSpace

    gains = [Gain(f"kp_{k}", 10.0 * (k + 1), 20.0 * (k + 1), 3, unit="N m/rad") for k in range(12)]
    return GainSpace(tuple(gains), name="twelve")


def test_twelve_gains_have_twelve_colours_bounds_labels_and_integer_ticks():
    from matplotlib.colors import to_hex

    space = _cassie_like_space()
    best = np.stack([space.low + (space.high - space.low) * f for f in (0.0, 0.5, 1.0, 0.5)])
    fig = P.best_guess_history_figure(best, space, levels=[1, 2, 3, None])
    gains_ax, labels_ax = fig.axes
    lines = gains_ax.get_lines()
    assert len({to_hex(line.get_color()) for line in lines}) == 12  # no colour used twice
    legend = [t.get_text() for t in gains_ax.get_legend().get_texts()]
    assert legend[0] == "kp_0 (10\u201320 N m/rad)"  # physical bounds and unit
    assert legend[11] == "kp_11 (120\u2013240 N m/rad)"
    # The labels: their own colours (none is a gain's), a legend, named ticks.
    label_colours = {to_hex(c.get_facecolor()[0]) for c in labels_ax.collections}
    assert label_colours == {to_hex(c) for c in P.LEVEL_COLORS}
    assert not label_colours & {to_hex(line.get_color()) for line in lines}
    assert [t.get_text() for t in labels_ax.get_legend().get_texts()] == [
        "very bad",
        "neutral",
        "very good",
    ]
    assert [t.get_text() for t in labels_ax.get_yticklabels()] == [
        "very bad",
        "neutral",
        "very good",
    ]
    fig.canvas.draw()  # integer iteration ticks only
    ticks = labels_ax.get_xticks()
    assert np.allclose(ticks, np.round(ticks))
    assert gains_ax.get_ylabel().startswith("best guess")


def test_torques_name_joints_and_label_their_limits_and_portraits_have_units():
    traj = _trajectory()
    traj = Trajectory(
        **{
            **traj.__dict__,
            "output_names": ("stance_knee", "stance_hip", "swing_hip", "swing_knee"),
        }
    )
    fig = P.torques_figure(traj)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in panels] == ["left hip", "left knee", "right hip", "right knee"]
    for ax in panels:
        assert ax.get_ylabel() == "torque [N m]"
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "limit \u00b122 N m" in labels and "foot strike" in labels
    assert P.actuator_names(_trajectory(), 4) == [f"actuator {k}" for k in range(1, 5)]
    assert P.actuator_names(_trajectory({"actuator_names": list("abcd")}), 4) == list("abcd")
    cassie = P.actuator_names(Trajectory(**{**traj.__dict__, "output_names": ("pelvis_roll",)}), 10)
    assert cassie[0] == "left hip roll" and cassie[-1] == "right foot" and len(set(cassie)) == 10
    fig = P.phase_portraits_figure(traj)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "error [rad]" and ax.get_ylabel() == "error rate [rad/s]"
    ya = 0.3 + traj.y
    fig = P.phase_portraits_figure(
        Trajectory(**{**traj.__dict__, "output_names": ("stance_leg_length", "b", "c", "d"),
                      "extra": {"y_actual": ya, "dy_actual": traj.dy + 1}})
    )  # fmt: skip
    assert fig.axes[0].get_xlabel() == "stance_leg_length [m]"
    assert fig.axes[0].get_ylabel() == "d/dt stance_leg_length [m/s]"


def test_posterior_pairs_share_one_labelled_colour_scale_in_physical_units():
    space = amber_space()
    tuner = QuadraticPosterior(space, space.index_to_value([3, 0, 4, 1, 2, 2]))
    fig = P.posterior_pairs_figure(tuner, space.index_to_value([1, 1, 1, 1, 1, 1]))
    images = [im for ax in fig.axes for im in ax.get_images()]
    assert len(images) == 6  # max_pairs
    assert len({im.norm.vmin for im in images}) == 1 and len({im.norm.vmax for im in images}) == 1
    every = np.concatenate([im.get_array().ravel() for im in images])
    assert images[0].norm.vmin == pytest.approx(every.min())
    assert images[0].norm.vmax == pytest.approx(every.max())
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == 1 and bars[0].get_ylabel() == "posterior mean utility"
    heat = images[0].axes
    assert heat.get_xlabel() == "q_knee_pos" and heat.get_ylabel() == "q_hip_pos"
    assert [t.get_text() for t in heat.get_xticklabels()] == [f"{v:.3g}" for v in space.grid(0)]
    assert heat.get_xticklabels()[-1].get_text() == "1.5e+03"  # physical values, not 0..1
