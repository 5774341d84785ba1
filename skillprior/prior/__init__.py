"""Priors over feature relevance p(γ_j = 1): the meta-level prior and the uniform baseline.

Both expose ``forward(meta (..., H)) → (...,)`` and ``skill_prior(meta (..., N_demos, M, H)) →
(..., M)`` in float64, and save/restore through ``state_dict``.
"""

from skillprior.prior.irls import IRLSResult, irls_logistic
from skillprior.prior.meta import (
    CALIBRATIONS,
    DEFAULT_RIDGE,
    N_META,
    PROB_EPS,
    IRLSConvergenceWarning,
    MetaPrior,
    case_control_offset,
)
from skillprior.prior.training_set import TrainingSet, n_positives_selected, select_training_set
from skillprior.prior.uniform import UniformPrior

__all__ = [
    "CALIBRATIONS",
    "DEFAULT_RIDGE",
    "N_META",
    "PROB_EPS",
    "IRLSConvergenceWarning",
    "IRLSResult",
    "MetaPrior",
    "TrainingSet",
    "UniformPrior",
    "case_control_offset",
    "irls_logistic",
    "n_positives_selected",
    "select_training_set",
]
