"""seeddem: the analysis layer of the buckwheat DEM study package.

Geometry (seed meshes, sphere packings, clump templates), the headless YADE runner, designs of
experiments, regression/ANOVA, calibration and the sim-to-real gap diagnosis. Runs in the project's
virtualenv; YADE-side code lives in ``yade_scripts/`` and is reached only through files.
"""
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
YADE_SCRIPTS = PROJECT_ROOT / "yade_scripts"
GEOMETRY_DIR = PROJECT_ROOT / "geometry"
RESULTS_DIR = PROJECT_ROOT / "results"
