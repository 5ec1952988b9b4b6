"""BoTorch's preference-learning recipe behind ask/tell: ``PairwiseGP`` + analytic EUBO.

The field's standard preference BO, as in BoTorch's preference-learning tutorial, for
comparing the project's own GP preference tuner (:mod:`tuners.preference`) with a
reference implementation:

* **model** -- :class:`botorch.models.PairwiseGP` (probit preference likelihood, Laplace
  approximation) on the visited actions in unit coordinates (``space.index_to_unit``),
  with BoTorch's default kernel and priors (scaled RBF with one lengthscale per gain,
  Gamma(2.4, 2.7) lengthscale prior, smoothed-box outputscale prior), its
  hyperparameters fitted by :func:`botorch.fit.fit_gpytorch_mll` on
  :class:`~botorch.models.pairwise_gp.PairwiseLaplaceMarginalLogLikelihood`. The model is
  rebuilt and refitted from scratch after every tell that adds a comparison, so the
  posterior is a function of the feedback log alone and :meth:`Tuner.from_state` (which
  re-tells the log) rebuilds it exactly.
* **decision** -- :class:`~botorch.acquisition.preference.AnalyticExpectedUtilityOfBestOption`
  with ``previous_winner`` = the previous action (the paper's protocol compares the next
  action with the one before it), maximized over grid actions: a candidate set (the
  visited actions, ``n_candidates`` uniform grid actions from the tuner's generator and
  the coordinate neighbours of the incumbent), then hill climbing on the grid
  (:func:`tuners.gp.search.hill_climb`, ``local_steps`` moves from the three best
  candidates).
* **best guess** -- the visited action with the highest posterior mean (the centre of
  the grid before any comparison).

A k-way choice (:class:`~gains_core.feedback.Choice`) is broken into ``k - 1`` pairwise
comparisons, the pick against each other action shown (``PairwiseGP`` takes only pairs);
"no preference" among ``k`` as every pair both ways, as for a pairwise tie.

"No preference" answers (outcome 0): ``PairwiseGP`` has no tie likelihood, and the
tutorial's data have no ties. By default (``ties="both"``) a tie is told to the model as
one comparison each way, ``a > b`` and ``b > a``: the product of the two probit terms
peaks at ``f(a) = f(b)``, so it pulls the two utilities together (the project's own
tuners count a tie as half a win for each side, :mod:`tuners.preference`; this is a whole
comparison each way, in BoTorch's own likelihood). ``ties="skip"`` drops them,
and then the tuner can stall: on the noise-free 12-gain check two grid actions on either
side of the optimum's level in one gain are equally good, the answer is a tie, nothing is
learned, and EUBO against the new previous action asks the other one again -- seed 0
alternated between two such actions from iteration 82 on (see the figures below). A
comparison of an action with itself is
always skipped, and the previous action is never asked again. Until the first comparison
the tuner asks uniform random grid actions from its generator.

Randomness: the candidates come from the tuner's ``numpy`` generator (drawn in ``ask``).
BoTorch's fit draws too -- ``PairwiseGP`` perturbs its Newton start with the global
``numpy`` generator, and a failed fit attempt restarts from hyperparameters drawn from
their priors with the global torch generator. Those draws come from generators seeded by
the tuner's seed and the number of comparisons, not from the tuner's generator, whose
position during a replay differs from the original run's (``from_state`` re-tells
without asking); the global torch and numpy states are saved and restored around the
work, so the tuner neither disturbs nor depends on anyone else's draws. Torch runs in
double precision with one thread (the caller's thread count is restored afterwards).

Timing: the ask + tell time is mostly the refit (``fit_gpytorch_mll``'s L-BFGS, each
step a Laplace mode search), which grows with the comparisons. Median over iterations
46-55 and 96-105 of three runs (seeds 0-2) on the 12-gain ``cassie`` space
(``make_space("cassie")``, the noise-free check, default options, one torch thread):
0.35 s at iteration 50 and 1.08 s at iteration 100 -- on a 2-core machine shared with
other work, so a rough guide only.

The ties rule on those runs (best guess's check utility at iteration 105, 0 is the
optimum): -0.14, -0.14, 0.00 with ``ties="both"``; -0.29, -0.25, -0.47 with ``"skip"``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, ClassVar

import numpy as np

from gains_core.errors import InvalidConfiguration, MissingDependency, UnknownName
from gains_core.feedback import Feedback
from gains_core.spaces import GainSpace
from tuners.base import Tuner
from tuners.gp.search import hill_climb
from tuners.gp.subsets import coordinate_neighbours, random_actions, unique_rows

__all__ = ["BoTorchTuner", "PairwisePosterior", "fit_pairwise_gp"]

#: Candidates the hill climbing starts from (the best-scored ones).
HILL_CLIMB_STARTS = 3
#: What a "no preference" answer can tell the model (the ``ties`` option).
TIE_RULES = ("both", "skip")


def _import_botorch() -> dict[str, Any]:
    """The BoTorch and torch pieces the tuner uses; raises :class:`MissingDependency`."""
    try:
        import torch
        from botorch.acquisition.preference import AnalyticExpectedUtilityOfBestOption
        from botorch.exceptions.errors import ModelFittingError
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import PairwiseGP
        from botorch.models.pairwise_gp import PairwiseLaplaceMarginalLogLikelihood
    except ImportError as exc:
        raise MissingDependency(
            "The botorch tuner needs torch and botorch: "
            'pip install torch==2.13.0 && pip install -e ".[botorch]"'
        ) from exc
    return {
        "torch": torch,
        "PairwiseGP": PairwiseGP,
        "PairwiseLaplaceMarginalLogLikelihood": PairwiseLaplaceMarginalLogLikelihood,
        "fit_gpytorch_mll": fit_gpytorch_mll,
        "ModelFittingError": ModelFittingError,
        "EUBO": AnalyticExpectedUtilityOfBestOption,
    }


@contextmanager
def _torch_session(torch: Any, seed: np.random.SeedSequence | None = None) -> Iterator[None]:
    """One torch thread and, with ``seed``, global torch and numpy generators seeded from
    it; the caller's thread count and generator states are restored afterwards."""
    threads = torch.get_num_threads()
    outside = (torch.get_rng_state(), np.random.get_state()) if seed is not None else None
    torch.set_num_threads(1)
    if seed is not None:
        torch_seed, numpy_seed = seed.generate_state(2)
        torch.manual_seed(int(torch_seed))
        np.random.seed(int(numpy_seed))
    try:
        yield
    finally:
        if outside is not None:
            torch.set_rng_state(outside[0])
            np.random.set_state(outside[1])
        torch.set_num_threads(threads)


class PairwisePosterior:
    """A fitted ``PairwiseGP``: the latent utility's posterior given the comparisons.

    Args:
        model: the fitted ``botorch.models.PairwiseGP`` (eval mode).
        botorch: the pieces of :func:`_import_botorch`.
        fitted: whether ``fit_gpytorch_mll`` succeeded (``False``: BoTorch's initial
            hyperparameters, after every fit attempt failed).
    """

    def __init__(self, model: Any, botorch: dict[str, Any], *, fitted: bool = True):
        self.model = model
        self.fitted = fitted
        self._botorch = botorch

    def _tensor(self, X: np.ndarray) -> Any:
        return self._botorch["torch"].as_tensor(np.asarray(X, dtype=np.float64))

    def predict(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of the latent utility at unit coordinates
        ``X (n, v)``, each ``(n,)``."""
        torch = self._botorch["torch"]
        with torch.no_grad():
            post = self.model.posterior(self._tensor(X))
            mean = post.mean.reshape(-1).numpy().copy()
            var = post.variance.reshape(-1).numpy().copy()
        return mean, var

    def eubo(self, X: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """BoTorch's analytic EUBO of comparing each candidate with ``reference``.

        Args:
            X: ``(c, v)`` candidates, unit coordinates.
            reference: ``(v,)`` unit coordinates of the action they will be compared with.

        Returns:
            ``(c,)`` values of ``E[max(f(x), f(r))] - E[f(r)]`` (latent units).
        """
        torch = self._botorch["torch"]
        acquisition = self._botorch["EUBO"](
            pref_model=self.model, previous_winner=self._tensor(reference).reshape(1, -1)
        )
        with torch.no_grad():
            values = acquisition(self._tensor(X).unsqueeze(-2))  # (c, 1, v) -> (c,)
        return values.reshape(-1).numpy().copy()

    @property
    def hyperparameters(self) -> dict[str, Any]:
        """The fitted ``lengthscale`` (one per gain, unit coordinates) and ``outputscale``
        (prior variance of the latent utility)."""
        kernel = self.model.covar_module
        return {
            "lengthscale": kernel.base_kernel.lengthscale.detach().reshape(-1).numpy().tolist(),
            "outputscale": float(kernel.outputscale.detach()),
        }


def fit_pairwise_gp(
    X: np.ndarray,
    comparisons: np.ndarray,
    *,
    seed: np.random.SeedSequence,
    botorch: dict[str, Any] | None = None,
) -> PairwisePosterior:
    """Fit BoTorch's ``PairwiseGP`` with its default priors by ``fit_gpytorch_mll``.

    Args:
        X: ``(n, v)`` data points, unit coordinates.
        comparisons: ``(m, 2)`` rows of data point positions, winner first (``m >= 1``).
        seed: seeds the global torch and numpy generators that BoTorch draws from during
            the fit (their outside states are restored afterwards).
        botorch: the pieces of :func:`_import_botorch` (imported when ``None``).

    Returns:
        The fitted posterior; when every fit attempt fails (BoTorch's
        ``ModelFittingError``) the model keeps BoTorch's initial hyperparameters and
        :attr:`PairwisePosterior.fitted` is ``False``.
    """
    bt = _import_botorch() if botorch is None else botorch
    torch = bt["torch"]
    with _torch_session(torch, seed):
        datapoints = torch.as_tensor(np.asarray(X, dtype=np.float64))
        pairs = torch.as_tensor(np.asarray(comparisons, dtype=np.int64))
        model = bt["PairwiseGP"](datapoints, pairs)
        mll = bt["PairwiseLaplaceMarginalLogLikelihood"](model.likelihood, model)
        try:
            bt["fit_gpytorch_mll"](mll)
        except bt["ModelFittingError"]:
            model = bt["PairwiseGP"](datapoints, pairs)  # BoTorch's initial values
            model.eval()
            return PairwisePosterior(model, bt, fitted=False)
    return PairwisePosterior(model, bt)


class BoTorchTuner(Tuner):
    """BoTorch's ``PairwiseGP`` with analytic EUBO (the field's preference-BO reference).

    Args:
        space: the gain space.
        seed: seed of the tuner's generator (candidates, first actions) and of BoTorch's
            draws during each fit.
        n_candidates: uniform random grid actions added to the candidate set at each ask
            (besides the visited actions and the incumbent's coordinate neighbours).
        local_steps: hill-climbing moves of the EUBO on the grid from each of the three
            best candidates (0: pick the best candidate).
        ties: what a "no preference" answer tells the model: ``"both"`` (default), one
            comparison each way, which pulls the two utilities together; ``"skip"``,
            nothing (the actions are still visited).

    Raises:
        MissingDependency: torch or botorch is not installed.
        InvalidConfiguration: a negative or non-integer ``n_candidates`` or
            ``local_steps``.
        UnknownName: ``ties`` is not ``"both"`` or ``"skip"``.
    """

    name: ClassVar[str] = "botorch"
    feedback_kinds: ClassVar[frozenset[str]] = frozenset({"preference"})

    def __init__(
        self,
        space: GainSpace,
        *,
        seed: int | None = None,
        n_candidates: int = 256,
        local_steps: int = 10,
        ties: str = "both",
    ):
        super().__init__(
            space, seed=seed, n_candidates=n_candidates, local_steps=local_steps, ties=ties
        )
        if ties not in TIE_RULES:
            raise UnknownName("botorch tie rule", str(ties), TIE_RULES)
        for option, value in (("n_candidates", n_candidates), ("local_steps", local_steps)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise InvalidConfiguration(f"{option} must be an integer >= 0, got {value!r}.")
        self._botorch = _import_botorch()
        self.n_candidates = int(n_candidates)
        self.local_steps = int(local_steps)
        self.ties = ties
        self._index_of: dict[tuple[int, ...], int] = {}
        self._points: list[np.ndarray] = []
        self._comparisons: list[tuple[int, int]] = []  # (winner, loser) data point positions
        self._posterior: PairwisePosterior | None = None

    # ------------------------------------------------------------------ data points
    @property
    def visited(self) -> np.ndarray:
        """Grid indices of the data points, ``(n, v)``, in order of first appearance."""
        if not self._points:
            return np.zeros((0, self.space.dim), dtype=np.int64)
        return np.array(self._points, dtype=np.int64)

    @property
    def comparisons(self) -> np.ndarray:
        """The comparisons learned from, ``(m, 2)`` data point positions (rows of
        :attr:`visited`), winner first (a tie with ``ties="both"``: one row each way)."""
        return np.array(self._comparisons, dtype=np.int64).reshape(-1, 2)

    def _fit_seed(self, n_comparisons: int) -> np.random.SeedSequence:
        return np.random.SeedSequence([0 if self.seed is None else int(self.seed), n_comparisons])

    # ------------------------------------------------------------------ model
    def _observe(self, feedback: Feedback, index: np.ndarray) -> None:
        # Work on copies and commit only after the fit, so a failure changes nothing.
        index_of = dict(self._index_of)
        points = list(self._points)

        def point(grid_index: np.ndarray) -> int:
            key = tuple(int(i) for i in grid_index)
            if key not in index_of:
                index_of[key] = len(points)
                points.append(np.array(key, dtype=np.int64))
            return index_of[key]

        comparisons = list(self._comparisons)
        pref = feedback.preference
        if pref is not None and not pref.is_tie:
            winner = point(self.space.value_to_index(np.asarray(pref.winner)))
            loser = point(self.space.value_to_index(np.asarray(pref.loser)))
            if winner != loser:
                comparisons.append((winner, loser))
        elif pref is not None:  # a tie: one comparison each way, or none
            first = point(self.space.value_to_index(np.asarray(pref.first)))
            second = point(self.space.value_to_index(np.asarray(pref.second)))
            if self.ties == "both" and first != second:
                comparisons += [(first, second), (second, first)]
        choice = feedback.choice
        if choice is not None:  # rank breaking: the pick beat each other action shown
            shown = [point(self.space.value_to_index(np.asarray(o))) for o in choice.options]
            if choice.chosen is not None:
                winner = shown[choice.chosen]
                comparisons += [(winner, other) for other in shown if other != winner]
            elif self.ties == "both":
                comparisons += [(a, b) for a in shown for b in shown if a != b]
        point(index)
        posterior = self._posterior
        if len(comparisons) != len(self._comparisons):
            posterior = fit_pairwise_gp(
                self.space.index_to_unit(np.array(points, dtype=np.int64)),
                np.array(comparisons, dtype=np.int64),
                seed=self._fit_seed(len(comparisons)),
                botorch=self._botorch,
            )
        self._index_of, self._points, self._comparisons = index_of, points, comparisons
        self._posterior = posterior

    def posterior(self) -> PairwisePosterior | None:
        """The fitted ``PairwiseGP`` posterior, or ``None`` before the first comparison."""
        return self._posterior

    def _predict_unit(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        torch = self._botorch["torch"]
        if self._posterior is None:  # BoTorch's prior: mean 0, outputscale 1
            return np.zeros(X.shape[0]), np.ones(X.shape[0])
        with _torch_session(torch):
            return self._posterior.predict(X)

    def predict(self, gains: Any) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of the latent utility at physical ``gains``
        ``(n, v)`` or ``(v,)`` (any in-bounds values, not only grid points), each ``(n,)``
        (latent units; before the first comparison, BoTorch's initial prior: 0 and 1)."""
        return self._predict_unit(self._unit_points(gains))

    def posterior_mean(self, gains: Any) -> np.ndarray:
        """Posterior mean of the latent utility at physical ``gains`` ``(n, v)``, ``(n,)``."""
        return self.predict(gains)[0]

    def _best_index(self) -> np.ndarray:
        if self._posterior is None:
            return (self.space.levels - 1) // 2
        visited = self.visited
        mean, _ = self._predict_unit(self.space.index_to_unit(visited))
        return visited[int(np.argmax(mean))]

    # ------------------------------------------------------------------ decision
    def _ask_index(self) -> np.ndarray:
        if self._posterior is None:
            return self.space.sample_index(self.rng)
        posterior = self._posterior
        incumbent = self._best_index()
        previous = self.space.value_to_index(np.asarray(self.feedback[-1].gains))
        reference = self.space.index_to_unit(previous)
        candidates = unique_rows(
            [
                self.visited,
                incumbent[None, :],
                coordinate_neighbours(self.space, incumbent, 1),
                random_actions(self.space, self.rng, self.n_candidates),
            ],
            self.space.dim,
        )

        def score(grid_index: np.ndarray) -> np.ndarray:
            # The previous action itself is never asked again (a comparison with itself
            # teaches nothing), and is left out of the batch: the pair (r, r) has a
            # singular covariance, and BoTorch's batched Cholesky then adds jitter to
            # every pair of the batch (shifting their EUBO by ~1e-5).
            values = np.full(len(grid_index), -np.inf)
            other = np.any(grid_index != previous, axis=1)
            if np.any(other):
                unit = self.space.index_to_unit(grid_index[other])
                values[other] = posterior.eubo(unit, reference)
            return values

        with _torch_session(self._botorch["torch"]):
            values = score(candidates)
            if self.local_steps == 0:
                return candidates[int(np.argmax(values))]
            top = np.argsort(-values, kind="stable")[:HILL_CLIMB_STARTS]
            best, _ = hill_climb(
                self.space, score, candidates[top], values[top], max_steps=self.local_steps
            )
        return best
