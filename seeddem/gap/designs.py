"""Named experiment designs: which experiments, condition points and observables synthetic data hold.

A design has the observation format's shape without values: {experiment: {"fixed": {...}, "points":
[{"id", "conditions", "observables": [names]}]}}. ``gap-synth`` fills it from a truth file.
"""

# the experiment blocks the designs share (read-only: skeleton_rows copies what it uses)
_INCLINE_STEEL = {'id': 'steel', 'conditions': {'wall_material': 'steel'}, 'observables': ['sliding_angle_deg']}
_INCLINE_RANDOM = {'id': 'steel_random', 'conditions': {'wall_material': 'steel', 'pose': 'random'},
                   'observables': ['sliding_angle_deg']}
_DROPS = {'fixed': {'wall_material': 'steel'}, 'points': [
    {'id': 'h500', 'conditions': {'drop_height': 0.5}, 'observables': ['restitution']},
    {'id': 'h20', 'conditions': {'drop_height': 0.02}, 'observables': ['restitution']}]}
_LIFT_STEEL = {'fixed': {'wall_material': 'steel'}, 'points': [
    {'id': 'steel', 'conditions': {}, 'observables': ['repose_angle_surface_deg', 'pile_height_mm', 'base_radius_mm']}]}
_SINGLE_SEED = {'incline': {'fixed': {'pose': 'flat'}, 'points': [_INCLINE_STEEL]}, 'drop': _DROPS}

DESIGNS = {
    # the validation suite: cheap single-seed tests at several conditions (the incline flat and in random
    # poses) + one smoke lift on steel. The random-pose incline (12 tilts per run: effects.CONDITION_FIXED)
    # is what makes shape detectable: lambda 6.9 without it, 34.5 with it at level 2 (docs/
    # GAP_DIAGNOSIS_ANALYSIS.md section 7)
    'synthetic': dict(_SINGLE_SEED, lift=_LIFT_STEEL,
                      incline={'fixed': {'pose': 'flat'}, 'points': [_INCLINE_STEEL, _INCLINE_RANDOM]}),
    # the CI-sized design: single-seed tests only (seconds per run)
    'single': _SINGLE_SEED,
    # the CI test (tests/test_gap_yade.py): three single-seed points
    'ci': _SINGLE_SEED,
}


def skeleton_rows(design):
    """Obs-like rows (experiment, point, observable, conditions) of a design, values absent."""
    from seeddem.gap.data import Obs
    from seeddem.gap.effects import EXPERIMENTS
    rows = []
    for exp, block in DESIGNS[design].items():
        for pt in block['points']:
            cond = dict(EXPERIMENTS[exp]['defaults'])
            cond.update(block.get('fixed', {}))
            cond.update(pt['conditions'])
            for o in pt['observables']:
                rows.append(Obs(exp, pt['id'], o, cond, float('nan'), float('nan'), float('nan'), 0))
    return rows
