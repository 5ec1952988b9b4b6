"""The loop glue shared by the GP tuners: data bookkeeping, posterior, subset, acquisition.

A :class:`GPTuner` keeps the distinct actions it has heard about (its data points), turns
the feedback into :class:`~tuners.gp.laplace.Observations` (subclasses say how), fits a
:class:`~tuners.gp.laplace.LaplacePosterior` when asked, and then

* **ask**: builds the decision subset (:class:`~tuners.gp.subsets.SubsetRule`: visited
  actions plus a random line through the incumbent, LineCoSpar), lets the acquisition
  choose among it, and for pointwise acquisitions improves the choice by hill climbing the
  acquisition over the grid;
* **best**: the argmax of the posterior mean over the visited actions.

All randomness is drawn in ``ask`` from the tuner's generator; the posterior is refitted
at every ``tell`` (Newton warm-started from the previous mode) and, like the best guess, is
a function of the feedback log alone, so :meth:`Tuner.from_state` (which re-tells the log
and restores the generator) reproduces the next ask exactly.

Defaults (unit coordinates; chosen on the check problems with seeds 100-159, never on the
seeds the benchmarks report, 0-39; see ``benchmarks/check_shapes.py`` and
``benchmarks/learning_curves.py``):

* ``acquisition="eubo"``: the paper's Thompson sampling (``acquisition="thompson"``, one
  option away) lost to it in every cell of the 12-gain check (e.g. ordinal, 90 %-correct,
  seeds 100-119: -0.56 against -0.31 at iteration 100).
* RBF kernel with lengthscale 0.6 of each gain's range for every gain as the starting
  point: 0.4 and 1.0 (and Matern-5/2 with 0.8-1.0) were clearly worse with fixed values.
  In 12 dimensions two random actions are ~1.6 apart, so 0.6 keeps neighbours (1/7
  apart) strongly correlated while far actions are nearly independent.
* ``variance = 1`` and ``bias = 1``: a constant offset with prior variance 1 is part of
  the kernel, i.e. the prior mean is learned. Preferences cannot see it; ordinal labels
  place it. Without it, every unvisited action sits at the prior mean 0 ("neutral") above
  the visited "very bad" ones and the acquisitions chase them.
* Hyperparameters from the data (``learn``): any of the lengthscales (one per gain), the
  signal variance and the likelihoods' parameters at the maximum a posteriori of the
  Laplace evidence (:mod:`tuners.gp.hyperparameters`), each with a log-normal prior centred
  on the configured value (spread ``prior_spread``), refitted after 10 tells and every 10
  after that. By default only the ordinal tuner's cut-points and label noise are learned
  (:attr:`default_learn`): on the check shapes with 10 % flipped answers, learning the
  kernel's lengthscales and variance as well lost on the paper's distance check and on the
  multimodal shape and was only level where the gains' scales differ 30-fold (see
  :mod:`tuners.ordinal`). Plain evidence maximisation (no prior, the earlier coordinate
  search) chose lengthscales that were too short and made every tuner worse; learning
  ``preference_noise`` together with the rest drove it to 0.04 and cost 0.17 on the check.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName
from gains_core.feedback import Feedback
from gains_core.questions import QuestionRule
from gains_core.spaces import GainSpace
from tuners.base import Tuner
from tuners.gp.acquisitions import AcquisitionContext, make_acquisition
from tuners.gp.box import MOVE_AFTER, SearchBox, box_from_option
from tuners.gp.hyperparameters import GaussianPrior, fit_map
from tuners.gp.kernels import make_kernel
from tuners.gp.laplace import LaplacePosterior, Observations
from tuners.gp.lattice import REFINE_AFTER, Lattice, coarse_lattice, refined_focus
from tuners.gp.search import hill_climb
from tuners.gp.subsets import SubsetRule, unique_rows

__all__ = ["GPTuner"]

#: The learnable hyperparameters of the kernel (the others belong to likelihoods).
_KERNEL = frozenset({"lengthscale", "lengthscales", "variance"})


class GPTuner(Tuner):
    """Base of the GP tuners (``preference``, ``ordinal``, ``metric-bo``).

    Args:
        space: the gain space.
        seed: seed of the tuner's generator.
        kernel: ``"rbf"`` or ``"matern52"``.
        lengthscale: one lengthscale or one per gain, unit coordinates (of the initial
            ``box`` when there is one).
        variance: prior variance of the latent utility.
        bias: prior variance of an unknown constant offset of the utility.
        acquisition: ``"eubo"`` (default), ``"thompson"`` (the paper's rule), ``"ei"`` or
            ``"ucb"``.
        acquisition_options: keyword options of the acquisition (``beta``, ``xi``).
        lines: random lines through the incumbent in the decision subset.
        neighbour_radius: coordinate neighbours of the incumbent in the subset (``None``:
            0 for Thompson sampling, as in LineCoSpar; 1 for pointwise acquisitions).
        n_random: uniform grid actions added to the subset (``None``: 0 for Thompson
            sampling, 100 for pointwise acquisitions).
        local_steps: hill-climbing moves per start for pointwise acquisitions (``None``:
            10; Thompson sampling never climbs).
        jitter: diagonal jitter of the prior covariance, relative to ``variance``.
        learn: names of hyperparameters to fit to the data (maximum a posteriori of the
            Laplace evidence, :mod:`tuners.gp.hyperparameters`): ``"lengthscales"`` (one per
            gain), ``"lengthscale"`` (a common factor on every gain's lengthscale),
            ``"variance"`` and the subclass's own (``"preference_noise"``,
            ``"ordinal_noise"``, ``"thresholds"``, ``"noise_variance"``); ``None``: the
            class's :attr:`default_learn`, ``[]``: none (the paper's fixed values).
        learn_after: first number of feedback records at which to learn.
        learn_every: learn again after every this many feedback records.
        prior_spread: standard deviation of each learned hyperparameter's Gaussian prior,
            in unconstrained units (logarithms; latent units for the first ordinal
            cut-point), centred on the configured value; the search stays within 3 of them.
        box: ``None`` (ask anywhere in the space) or ``{"low": (v,), "high": (v,)}``, the
            initial box where the tuner asks (physical gains on the space's grid); the
            space's bounds are then the hard limits (:mod:`tuners.gp.box`).
        move_box: let the box follow the best guess, within the space's bounds (needs
            ``box``); the moves are replayed from the feedback log.
        compare_with: what the person compares each new action with: ``"previous"`` (the
            paper's protocol: the action before it) or ``"best"`` (the tuner's best guess
            after the last answer, the incumbent); the acquisition's reference follows.
        question_size: ``k``, the episodes each comparison question shows (2: the paper's
            pair; more: the person picks the best of ``k``, a
            :class:`~gains_core.feedback.Choice`, :mod:`gains_core.questions`); the EUBO
            acquisition then expects the best of the next action and the ``k - 1`` it
            will be shown with.
        question_rounds: ask once per round of ``question_size`` new episodes (qEUBO's
            protocol; each action of a round is chosen given those before it in the
            round, greedy sequential qEUBO) instead of after every episode.
        coarse_step: ask only on every ``coarse_step``-th level of every gain (a coarse
            grid inside the space's, which must then divide ``levels - 1``: build it with
            ``space.refined(coarse_step)``); 1: the space's grid.
        refine: let the grid refine where the posterior is confident the optimum lies
            (:mod:`tuners.gp.lattice`; needs ``coarse_step >= 2``, not with ``box``); the
            refinements are replayed from the feedback log.
        **config: subclass options, stored for :meth:`get_state`.
    """

    #: What ``learn=None`` learns (subclasses set their own).
    default_learn: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        kernel: str = "rbf",
        lengthscale: float | list[float] = 0.6,
        variance: float = 1.0,
        bias: float = 1.0,
        acquisition: str = "eubo",
        acquisition_options: Mapping[str, Any] | None = None,
        lines: int = 1,
        neighbour_radius: int | None = None,
        n_random: int | None = None,
        local_steps: int | None = None,
        jitter: float = 1e-6,
        learn: list[str] | tuple[str, ...] | None = None,
        learn_after: int = 10,
        learn_every: int = 10,
        prior_spread: float = 0.75,
        box: Mapping[str, Any] | None = None,
        move_box: bool = False,
        compare_with: str = "previous",
        question_size: int = 2,
        question_rounds: bool = False,
        coarse_step: int = 1,
        refine: bool = False,
        **config: Any,
    ):
        learn = values.names("learn", type(self).default_learn if learn is None else learn)
        acquisition_options = dict(acquisition_options or {})
        if isinstance(lengthscale, np.ndarray):
            lengthscale = lengthscale.tolist()
        if isinstance(box, Mapping):
            box = {k: np.asarray(v, dtype=float).tolist() for k, v in box.items()}
        super().__init__(
            space,
            seed=seed,
            kernel=kernel,
            lengthscale=lengthscale,
            variance=variance,
            bias=bias,
            acquisition=acquisition,
            acquisition_options=acquisition_options,
            lines=lines,
            neighbour_radius=neighbour_radius,
            n_random=n_random,
            local_steps=local_steps,
            jitter=jitter,
            learn=learn,
            learn_after=learn_after,
            learn_every=learn_every,
            prior_spread=prior_spread,
            box=box,
            move_box=move_box,
            compare_with=compare_with,
            question_size=question_size,
            question_rounds=question_rounds,
            coarse_step=coarse_step,
            refine=refine,
            **config,
        )
        self.kernel = make_kernel(
            kernel,
            space.dim,
            lengthscale,
            values.positive("variance", variance),
            values.nonnegative("bias", bias),
        )
        self.acquisition = make_acquisition(acquisition, **acquisition_options)
        pointwise = not self.acquisition.joint
        if neighbour_radius is None:
            neighbour_radius = 1 if pointwise else 0
        if n_random is None:
            n_random = 100 if pointwise else 0
        if local_steps is None:
            local_steps = 10 if pointwise else 0
        self.subset_rule = SubsetRule(lines, neighbour_radius, n_random)
        self.local_steps = values.integer("local_steps", local_steps, minimum=0)
        self.jitter = values.positive("jitter", jitter)
        self.learn_after = values.integer("learn_after", learn_after, minimum=1)
        self.learn_every = values.integer("learn_every", learn_every, minimum=1)
        self.prior_spread = values.positive("prior_spread", prior_spread)
        for name in learn:
            if name not in self._learnable():
                raise UnknownName("learnable hyperparameter", name, self._learnable())
        self.learn = learn
        move_box = values.flag("move_box", move_box)
        if move_box and box is None:
            raise InvalidConfiguration(
                "move_box needs a box: give box={'low': [...], 'high': [...]} inside the "
                "space, whose bounds are the hard limits the box may move within."
            )
        rule = QuestionRule(question_size, question_rounds, compare_with)  # validates
        self.compare_with = rule.compare_with
        self.question_size = rule.size
        self.question_rounds = rule.rounds
        self.box: SearchBox | None = None if box is None else box_from_option(space, box)
        self.move_box = move_box
        refine = values.flag("refine", refine)
        self.coarse: Lattice | None = None
        if isinstance(coarse_step, bool) or coarse_step != 1:
            if box is not None:
                raise InvalidConfiguration(
                    "coarse_step (and refine) cannot be combined with box: give one of them."
                )
            self.coarse = coarse_lattice(space, coarse_step)
        if refine and self.coarse is None:
            raise InvalidConfiguration(
                "refine needs coarse_step >= 2: the coarse grid the tuner starts on (the "
                "space's grid is the finest it may refine to)."
            )
        self.refine = refine
        self.focus: Lattice | None = None
        self._prior_center: dict[str, np.ndarray] = {}
        self._index_of: dict[tuple[int, ...], int] = {}
        self._points: list[np.ndarray] = []
        self._posterior: LaplacePosterior | None = None

    # ------------------------------------------------------------------ data points
    def _point(self, index: np.ndarray) -> int:
        """Position of the grid action ``index`` among the data points (added if new)."""
        key = tuple(int(i) for i in index)
        if key not in self._index_of:
            self._index_of[key] = len(self._points)
            self._points.append(np.array(key, dtype=np.int64))
        return self._index_of[key]

    def _point_of_gains(self, gains: tuple[float, ...]) -> int:
        return self._point(self.space.value_to_index(np.asarray(gains, dtype=float)))

    def _unit(self, index: np.ndarray) -> np.ndarray:
        """Grid indices ``(..., v)`` -> the GP's unit coordinates (the space's, or the
        initial box's when there is a box)."""
        if self.box is None:
            return self.space.index_to_unit(index)
        return self.box.index_to_unit(index)

    def _unit_of_gains(self, gains: Any) -> np.ndarray:
        """Physical ``gains`` ``(v,)`` or ``(n, v)``, validated -> the GP's unit coordinates
        ``(n, v)``."""
        unit = self._unit_points(gains)
        return unit if self.box is None else self.box.from_space_unit(unit)

    @property
    def search_box(self) -> dict[str, list[float]] | None:
        """The box where the tuner asks now, ``{"low": (v,), "high": (v,)}`` physical; with
        ``refine``, the focus where it asks on a finer grid, ``{"low", "high", "step"}``
        (:meth:`~tuners.gp.lattice.Lattice.bounds`); ``None`` without either (the whole
        space, on its grid or the coarse one)."""
        if self.box is not None:
            return self.box.bounds()
        return None if self.focus is None else self.focus.bounds()

    @property
    def visited(self) -> np.ndarray:
        """Grid indices of the data points, ``(n, v)``, in order of first appearance."""
        if not self._points:
            return np.zeros((0, self.space.dim), dtype=np.int64)
        return np.array(self._points, dtype=np.int64)

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def _record(self, feedback: Feedback, index: np.ndarray) -> None:
        """Validate ``feedback`` (raise :class:`InvalidFeedback` before changing anything)
        and store what the model uses."""

    @abstractmethod
    def _observations(self, n: int) -> list[Observations]:
        """The observation blocks over the current ``n`` data points."""

    def _prior_mean(self) -> float:
        return 0.0

    def _get_hyperparameter(self, name: str) -> float:
        """Current value of a learnable hyperparameter (subclasses add their own)."""
        if name == "lengthscale":
            return float(np.exp(np.mean(np.log(self.kernel.lengthscales))))
        if name == "variance":
            return self.kernel.variance
        raise UnknownName("learnable hyperparameter", name, self._learnable())

    def _set_hyperparameter(self, name: str, value: float) -> None:
        if name == "lengthscale":
            scale = value / self._get_hyperparameter("lengthscale")
            self.kernel = self.kernel.with_params(lengthscales=self.kernel.lengthscales * scale)
        elif name == "variance":
            self.kernel = self.kernel.with_params(variance=value)
        else:
            raise UnknownName("learnable hyperparameter", name, self._learnable())

    def _learnable(self) -> tuple[str, ...]:
        return ("lengthscale", "lengthscales", "variance")

    def _get_unconstrained(self, name: str) -> np.ndarray | None:
        """The hyperparameter ``name`` in unconstrained coordinates (logarithms), ``(k,)``;
        ``None`` while the model has nothing it applies to (subclasses add their own)."""
        if name == "lengthscales":
            return np.log(self.kernel.lengthscales)
        return np.array([np.log(self._get_hyperparameter(name))])

    def _set_unconstrained(self, name: str, value: np.ndarray) -> None:
        if name == "lengthscales":
            self.kernel = self.kernel.with_params(lengthscales=np.exp(value))
        else:
            self._set_hyperparameter(name, float(np.exp(value[0])))

    @property
    def hyperparameters(self) -> dict[str, float | list[float]]:
        """Current values of the learnable hyperparameters (``lengthscales`` and
        ``thresholds`` as lists)."""
        out: dict[str, float | list[float]] = {}
        for name in self._learnable():
            if name == "lengthscales":
                out[name] = self.kernel.lengthscales.tolist()
            else:
                value = self._get_hyperparameter(name)
                out[name] = value if np.ndim(value) == 0 else list(value)
        return out

    def _best_value(self, posterior: LaplacePosterior) -> float | None:
        """The value EI improves on: the best posterior mean at a visited action."""
        if posterior.X.shape[0] == 0:
            return None
        return float(np.max(posterior.f_hat))

    # ------------------------------------------------------------------ model
    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        self._record(feedback, index)
        self._point(index)
        told = self.n_told + 1  # the base class appends the feedback after this hook
        if (
            self.learn
            and told >= self.learn_after
            and (told - self.learn_after) % self.learn_every == 0
        ):
            self._posterior = self._learn_hyperparameters(self._fit(self._alpha()))
        else:
            self._posterior = self._fit(self._alpha())
        if self.move_box:
            self._move_box(self._posterior, told)
        if self.refine and told >= REFINE_AFTER:
            posterior = self._posterior
            self.focus = refined_focus(
                self.space,
                int(self.coarse.step[0]),
                self._best_index(),
                lambda index: posterior.predict(self._unit(index), full_cov=True),
            )

    def _move_box(self, posterior: LaplacePosterior, told: int) -> None:
        """Let the box follow the best guess (:meth:`SearchBox.moved`), from the
        :data:`~tuners.gp.box.MOVE_AFTER`-th tell on."""
        if told < MOVE_AFTER:
            return
        self.box = self.box.moved(
            self._best_index(),
            lambda index: posterior.predict(self._unit(index), full_cov=True),
        )

    def _learn_hyperparameters(self, posterior: LaplacePosterior) -> LaplacePosterior:
        """Set ``self.learn`` to their maximum a posteriori (:func:`fit_map`); the prior of
        each is centred on its value when it was first learned (the configured one)."""
        names, parts = [], []
        for name in self.learn:
            value = self._get_unconstrained(name)
            if value is not None:
                names.append(name)
                parts.append(value)
                self._prior_center.setdefault(name, value.copy())
        if not names or posterior.A.shape[0] == 0:
            return posterior
        sizes = np.cumsum([0] + [p.size for p in parts])
        theta0 = np.concatenate(parts)
        center = np.concatenate([self._prior_center[name] for name in names])
        prior = GaussianPrior(center, self.prior_spread)
        n = len(self._points)

        def set_all(theta: np.ndarray) -> None:
            for k, name in enumerate(names):
                self._set_unconstrained(name, theta[sizes[k] : sizes[k + 1]])

        def posterior_at(theta: np.ndarray, alpha0: np.ndarray | None) -> LaplacePosterior:
            set_all(theta)
            return self._fit(posterior.alpha if alpha0 is None else alpha0)

        def perturbed_at(theta: np.ndarray):
            def perturbed(i: int, delta: float):
                moved = theta.copy()
                moved[i] += delta
                set_all(moved)
                in_kernel = names[int(np.searchsorted(sizes, i, side="right")) - 1] in _KERNEL
                out = (self.kernel, None) if in_kernel else (None, self._observations(n))
                set_all(theta)
                return out

            return perturbed

        fit = fit_map(theta0, posterior_at, perturbed_at, prior)
        if fit is None:  # Newton converged nowhere: keep the hyperparameters and posterior
            set_all(theta0)
            return posterior
        set_all(fit.theta)
        return fit.posterior

    def _alpha(self) -> np.ndarray | None:
        """The current posterior's ``alpha`` (Newton's next starting point), if any."""
        return None if self._posterior is None else self._posterior.alpha

    def _fit(self, alpha0: np.ndarray | None) -> LaplacePosterior:
        """The posterior given every feedback so far; Newton starts from ``alpha0``.

        Fitting on every tell (not lazily) keeps the chain of warm starts a function of the
        feedback log, so a tuner restored by re-telling the log is bit-for-bit the same.
        """
        n = len(self._points)
        return LaplacePosterior(
            self._unit(self.visited),
            self.kernel,
            self._observations(n),
            prior_mean=self._prior_mean(),
            jitter=self.jitter,
            alpha0=alpha0,
        )

    def posterior(self) -> LaplacePosterior:
        """The Laplace posterior given every feedback so far (refitted at every tell)."""
        if self._posterior is None:
            self._posterior = self._fit(None)
        return self._posterior

    def predict(self, gains: Any) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of the latent utility at physical ``gains``
        ``(n, v)`` (any in-bounds values, not only grid points), each ``(n,)``."""
        return self.posterior().predict(self._unit_of_gains(gains))

    def posterior_mean(self, gains: Any) -> np.ndarray:
        """Posterior mean of the latent utility at physical ``gains`` ``(n, v)``, ``(n,)``."""
        return self.posterior().mean(self._unit_of_gains(gains))

    def _best_index(self) -> np.ndarray:
        if not self._points:
            if self.box is not None:
                return (self.box.low + self.box.high) // 2
            return (self.space.levels - 1) // 2
        post = self.posterior()
        return self.visited[int(np.argmax(post.mean(post.X)))]

    # ------------------------------------------------------------------ decision
    def _context(self, posterior: LaplacePosterior) -> AcquisitionContext:
        rule = self.question_rule
        if rule.is_choice:  # the k - 1 the next action will be shown with
            best = None
            if rule.compare_with == "best" and self.feedback:
                best = self.space.index_to_value(self._best_index())
            shown, _ = rule.shown_with(self.feedback, best)
            references = self._unit_of_gains(np.array(shown)) if shown else None
            return AcquisitionContext(
                reference=None if references is None else references[0],
                references=references,
                best_value=self._best_value(posterior),
            )
        reference = None
        if self.feedback:
            if self.compare_with == "best":
                reference = self._unit(self._best_index())
            else:
                reference = self.space.to_unit(np.asarray(self.feedback[-1].gains))
                if self.box is not None:
                    reference = self.box.from_space_unit(reference)
        return AcquisitionContext(reference=reference, best_value=self._best_value(posterior))

    def _ask_index(self) -> np.ndarray:
        if self.coarse is not None:
            lattices = [self.coarse] if self.focus is None else [self.coarse, self.focus]
            return self._ask_on_lattices(lattices)
        box = self.box
        if box is None:
            return self._ask_in(self.space, self.visited, lambda index: index)
        visited = self.visited
        inside = box.to_window(visited[box.contains(visited)])
        return box.to_space(self._ask_in(box.window, inside, box.to_space))

    def _ask_in(self, grid: GainSpace, visited: np.ndarray, to_space) -> np.ndarray:
        """The next action as grid indices of ``grid`` (the space, or the box as a space
        of its own), deciding among ``visited`` (``grid``'s indices) and the subset around
        the incumbent; ``to_space`` maps ``grid``'s indices to the space's."""
        if not self._points:
            return grid.sample_index(self.rng)
        post = self.posterior()
        incumbent = self._best_index()
        if self.box is not None:  # the line's centre: the incumbent, or its nearest in the box
            incumbent = self.box.to_window(np.clip(incumbent, self.box.low, self.box.high))
        candidates = self.subset_rule(grid, visited, incumbent, self.rng)
        X = self._unit(to_space(candidates))
        context = self._context(post)
        acq = self.acquisition
        if acq.joint or self.local_steps == 0:
            return candidates[acq.select(post, X, context, self.rng)]

        def score(idx: np.ndarray) -> np.ndarray:
            return acq.scores(post, self._unit(to_space(idx)), context)

        values = score(candidates)
        top = np.argsort(-values, kind="stable")[:3]
        best, _ = hill_climb(grid, score, candidates[top], values[top], max_steps=self.local_steps)
        return best

    def _ask_on_lattices(self, lattices: list[Lattice]) -> np.ndarray:
        """The next action (the space's grid indices) among every visited action and the
        subset of each lattice around the incumbent (:mod:`tuners.gp.lattice`); pointwise
        acquisitions then climb on the finest lattice that holds each of the top starts."""
        coarse = lattices[0]
        if not self._points:
            return coarse.to_space(coarse.grid.sample_index(self.rng))
        post = self.posterior()
        incumbent = self._best_index()
        visited = self.visited
        blocks = [visited]
        for lattice in lattices:
            on = lattice.from_space(visited[lattice.contains(visited)])
            subset = self.subset_rule(lattice.grid, on, lattice.nearest(incumbent), self.rng)
            blocks.append(lattice.to_space(subset))
        candidates = unique_rows(blocks, self.space.dim)
        context = self._context(post)
        acq = self.acquisition
        if acq.joint or self.local_steps == 0:
            return candidates[acq.select(post, self._unit(candidates), context, self.rng)]
        values = acq.scores(post, self._unit(candidates), context)
        top = np.argsort(-values, kind="stable")[:3]
        best, best_value = candidates[top[0]], float(values[top[0]])
        for lattice in reversed(lattices):  # finest first: each start climbs once
            held = [k for k in top if lattice.contains(candidates[k])]
            top = [k for k in top if k not in held]
            if not held:
                continue

            def score(k: np.ndarray, lattice: Lattice = lattice) -> np.ndarray:
                return acq.scores(post, self._unit(lattice.to_space(k)), context)

            starts = lattice.from_space(candidates[held])
            found, value = hill_climb(
                lattice.grid, score, starts, values[held], max_steps=self.local_steps
            )
            if value > best_value:
                best, best_value = lattice.to_space(found), value
        return best
