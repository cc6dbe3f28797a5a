"""Contact-parameter calibration.

* paper 1's chain, one module per stage: :mod:`.screening` (``pb``, ``steepest``), :mod:`.surface` (``bbd``,
  ``optimize``), :mod:`.validate`; :mod:`.chain` runs them in order and is the CLI
  (``python -m seeddem.calibration.chain STEP``); :mod:`.common` holds what the steps share (target, step files);
* :mod:`.adaptive`: the Gaussian-process calibration; :mod:`.compare`: both side by side;
* :mod:`.fill_reuse`: what starting every run from one settled fill costs;
* :mod:`.material_card`: the calibrated parameters with the model they belong to.
"""
from seeddem.calibration.common import (SCRIPT, SEED_BASE, STEPS, TARGET, TOL, parse_set, read_step, run_table,
                                        table_runs, write_table)
from seeddem.calibration.screening import auto_path, step_pb, step_steepest
from seeddem.calibration.surface import optimum_near_centre, step_bbd, step_optimize
from seeddem.calibration.validate import step_validate
from seeddem.calibration.chain import STEP_FUNCS, calibration, main, run_step

__all__ = ["SCRIPT", "SEED_BASE", "STEPS", "TARGET", "TOL", "parse_set", "read_step", "run_table", "table_runs",
           "write_table", "auto_path", "step_pb", "step_steepest", "optimum_near_centre", "step_bbd",
           "step_optimize", "step_validate", "STEP_FUNCS", "calibration", "main", "run_step"]
