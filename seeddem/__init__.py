"""seeddem: the analysis layer of the buckwheat DEM study package.

Runs in the project's virtualenv; the YADE side lives in ``yade_scripts/`` and is reached only through files
(parameters in, result JSON and pile CSV out). Subpackages, one concern each:

=================  ==========================================================================================
``stats``          designs of experiments, screening and response-surface statistics, factor files
``reports``        tables in Design-Expert layout, plots, the one-file HTML report
``geometry``       seed meshes, sphere packings, clump templates, the fluted-wheel device
``runs``           the YADE runner, studies, the run catalogue, archives, checkpoints, input checks
``papers``         the two papers' own tables and their studies analysed from those tables
``angle``          the repose angle of a pile: image and surface estimators, the digital angle ruler
``calibration``    paper 1's calibration chain, the adaptive calibration, material cards
``lift``           cylinder-lift studies: fills, comparisons, trends, tier offsets, fidelity cost
``metering``       paper 2's fluted-wheel metering studies
``gap``            the sim-to-real gap diagnosis
``bench``          benchmarks of the scenes and of the runner
=================  ==========================================================================================

Every command-line tool is ``python -m seeddem.<subpackage>.<tool>`` with a ``main(argv=None)`` that returns
its exit status (0 done, 2 bad input, 3 an optimiser that did not converge); the Makefile calls them.

The public API below is imported on first use, so ``import seeddem`` is cheap and pulls in no subpackage.
"""
from importlib import import_module
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
YADE_SCRIPTS = PROJECT_ROOT / "yade_scripts"
GEOMETRY_DIR = PROJECT_ROOT / "geometry"
RESULTS_DIR = PROJECT_ROOT / "results"

#: name -> (module, attribute, one line on what it is)
API = {
    "run_scene": ("seeddem.runs.runner", "run_scene", "one YADE scene in a fresh process -> RunResult"),
    "run_study": ("seeddem.runs.study", "run_study", "many runs, cached by the catalogue, in parallel"),
    "load_factor_file": ("seeddem.stats.factors", "load_factor_file", "a factor file (TOML) -> FactorSpec"),
    "build_design": ("seeddem.stats.doe", "build_design", "the design of a FactorSpec (coded + actual)"),
    "pb_anova": ("seeddem.stats", "pb_anova", "screening ANOVA of a two-level design"),
    "rsm_fit": ("seeddem.stats", "rsm_fit", "response-surface fit in coded and actual units"),
    "anova_table": ("seeddem.stats", "anova_table", "ANOVA of a response-surface fit"),
    "range_analysis": ("seeddem.stats", "range_analysis", "range analysis of an orthogonal test"),
    "read_pile_csv": ("seeddem.angle.measure", "read_pile_csv", "a pile CSV (x y z r) -> sphere array"),
    "measure_ruler": ("seeddem.angle.ruler", "measure_ruler", "the digital angle ruler's reading of a pile"),
    "calibrate_chain": ("seeddem.calibration.chain", "calibration", "paper 1's calibration chain, end to end"),
    "calibrate_adaptive": ("seeddem.calibration.adaptive", "calibrate", "the Gaussian-process calibration"),
    "read_material_card": ("seeddem.calibration.material_card", "read", "a material card -> dict"),
    "run_lift": ("seeddem.lift.fills", "run", "one cylinder-lift setting, several fills, summarised"),
    "run_metering": ("seeddem.metering.study", "run_one_study", "a metering study (L4, supplementary, speed)"),
    "load_gap_data": ("seeddem.gap.data", "load", "physical observations for the gap diagnosis"),
    "diagnose_gap": ("seeddem.gap.diagnose", "diagnose", "the sim-to-real gap diagnosis of one data set"),
}
__all__ = ["PROJECT_ROOT", "YADE_SCRIPTS", "GEOMETRY_DIR", "RESULTS_DIR", *API]


def __getattr__(name):
    if name in API:
        module, attribute, _ = API[name]
        return getattr(import_module(module), attribute)
    raise AttributeError(f"module 'seeddem' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(API))
