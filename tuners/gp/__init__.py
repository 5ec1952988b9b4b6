"""GP building blocks of the tuners: kernels, likelihoods, the Laplace posterior, decision
subsets and acquisitions. Nothing here knows about feedback records or the tuner loop."""

from tuners.gp.acquisitions import (
    ACQUISITIONS,
    Acquisition,
    AcquisitionContext,
    ExpectedBestOfPair,
    ExpectedImprovement,
    ThompsonSampling,
    UpperConfidenceBound,
    make_acquisition,
)
from tuners.gp.kernels import KERNELS, RBF, Kernel, Matern52, make_kernel
from tuners.gp.laplace import LaplaceObjective, LaplacePosterior, Observations
from tuners.gp.likelihoods import (
    GaussianLikelihood,
    Likelihood,
    OrdinalLikelihood,
    PreferenceLikelihood,
    log_sigmoid_diff,
)
from tuners.gp.subsets import SubsetRule, coordinate_neighbours, line_through

__all__ = [
    "ACQUISITIONS",
    "Acquisition",
    "AcquisitionContext",
    "ExpectedBestOfPair",
    "ExpectedImprovement",
    "ThompsonSampling",
    "UpperConfidenceBound",
    "make_acquisition",
    "KERNELS",
    "RBF",
    "Kernel",
    "Matern52",
    "make_kernel",
    "LaplaceObjective",
    "LaplacePosterior",
    "Observations",
    "GaussianLikelihood",
    "Likelihood",
    "OrdinalLikelihood",
    "PreferenceLikelihood",
    "log_sigmoid_diff",
    "SubsetRule",
    "coordinate_neighbours",
    "line_through",
]
