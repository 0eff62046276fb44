"""Parameter estimation with casadi + IPOPT: single or multiple shooting, exact sensitivities.

A user names the parameters to estimate (any symbolic parameter of a compiled
:class:`~pbc_bond.simulate.Model`), with start values and bounds, and gives experiments:
each with its own fixed parameters, an end time and measurements (:mod:`.problem`).  The
formulations (:mod:`.shooting`) turn them into an NLP, :mod:`.ipopt_run` runs IPOPT under a
wall-time budget with its log captured, and :mod:`.statistics` gives the covariance, standard
errors, Student-t intervals and correlations.  :mod:`.multistart` adds global search.
"""
from .api import METHODS, fit, residual_function
from .oracle import LeastSquaresOracle
from .problem import Experiment, Measurement, Problem, build_problem, experiment_grid
from .result import FitResult
from .shooting import FORWARD, fwd_jacobian
from .statistics import covariance, gauss_newton_step_over_se, t_quantile

#: names kept for callers of the single-module version
_grid = experiment_grid
_LeastSquaresOracle = LeastSquaresOracle

__all__ = ["fit", "residual_function", "Experiment", "Measurement", "FitResult", "Problem", "build_problem",
           "experiment_grid", "LeastSquaresOracle", "FORWARD", "fwd_jacobian", "covariance",
           "gauss_newton_step_over_se", "t_quantile", "METHODS"]
