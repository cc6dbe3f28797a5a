"""Statistics and designs of experiments: small functions over numpy arrays, checked against the papers' tables.

Screening (:mod:`.screening`; two-level, +-1 coded designs such as Plackett-Burman)
    :func:`pb_effects`, :func:`pb_sum_of_squares`, :func:`pb_anova`, :func:`standardized_effects`
Response surfaces (:mod:`.rsm`; full quadratic etc., any number of factors)
    :func:`model_terms`, :func:`model_matrix`, :func:`rsm_fit` (coded and actual coefficients),
    :func:`anova_table` (partial / type-III SS, lack of fit vs pure error), :func:`fit_statistics`,
    :func:`coded_to_actual_coefficients`, :func:`actual_to_coded_coefficients`
Optima (:mod:`.optimum`)
    :func:`rsm_optimum`, :func:`optimum_nearest_centre`, :func:`target_region`, :func:`compare_published_equation`
Orthogonal tests and lines (:mod:`.orthogonal`)
    :func:`range_analysis`, :func:`order_steps`, :func:`linear_fit`, :func:`inverse_linear`;
    :func:`relative_error_pct` (:mod:`.anova`)
Designs and factors
    :mod:`.doe` (design matrices), :mod:`.factors` (factor files), :mod:`.surrogate` (Gaussian process)

Everything takes and returns plain numbers / numpy arrays and small frozen dataclasses.
"""
from seeddem.stats.anova import Anova, AnovaRow, f_pvalue, relative_error_pct
from seeddem.stats.orthogonal import LinearFit, RangeAnalysis, inverse_linear, linear_fit, order_steps, range_analysis
from seeddem.stats.rsm import (ORDERS, RSMFit, actual_to_coded_coefficients, anova_table, coded_to_actual_coefficients,
                               fit_statistics, line_lack_of_fit, model_matrix, model_terms, partial_sum_of_squares,
                               press, pure_error, rsm_fit, term_name)
from seeddem.stats.screening import pb_anova, pb_effects, pb_sum_of_squares, standardized_effects
from seeddem.stats.optimum import (TARGET_ACCEPT, EquationCheck, TargetOptimum, TargetRegion,
                                   compare_published_equation, find_response_reassignments, optimum_nearest_centre,
                                   rsm_optimum, target_region)

__all__ = ["Anova", "AnovaRow", "f_pvalue", "relative_error_pct", "LinearFit", "RangeAnalysis", "inverse_linear",
           "linear_fit", "order_steps", "range_analysis", "ORDERS", "RSMFit", "actual_to_coded_coefficients",
           "anova_table",
           "coded_to_actual_coefficients", "fit_statistics", "line_lack_of_fit", "model_matrix", "model_terms",
           "partial_sum_of_squares", "press", "pure_error", "rsm_fit", "term_name", "pb_anova", "pb_effects",
           "pb_sum_of_squares", "standardized_effects", "TARGET_ACCEPT", "EquationCheck", "TargetOptimum",
           "TargetRegion", "compare_published_equation", "find_response_reassignments", "optimum_nearest_centre",
           "rsm_optimum", "target_region"]
