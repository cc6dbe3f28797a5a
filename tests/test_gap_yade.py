"""Gap diagnosis on real YADE runs, CI-sized (issue 6): one in-library case and the null case at smoke.

Single-seed tests only (incline + two drop heights; seconds per run), a run cache of its own, three
candidate effects. The withheld effect here is `shape` (the "real" seed is one step rounder than the model
clump): it must be ranked first and attributed; the null case must report no significant gap.
"""
import time

import pytest

from conftest import requires_yade
from seeddem.gap import report, synth
from seeddem.gap.data import parse
from seeddem.gap.simulate import Simulator

EFFECTS = ['shape', 'moisture_cohesion', 'wall_friction']


def _truth(name, effects, seed):
    return {'name': name, 'design': 'ci', 'model': 'tied', 'seed': seed, 'baseline': {'mus': 0.50, 'e': 0.45},
            'effects': effects, 'replicates': {'incline': 1, 'drop': 1},
            'noise': {'sliding_angle_deg': 0.5, 'restitution': 0.015}}


@requires_yade
def test_gap_diagnosis_on_yade_null_and_shape(tmp_path):
    t0 = time.time()
    sim = Simulator(tmp_path / 'runs', jobs=1, timeout=600, log=None)
    out = {}
    for name, effects, seed in (('ci_null', {}, 21), ('ci_shape', {'shape': 1}, 22)):
        doc = synth.synthesize(_truth(name, effects, seed), sim)
        n, rows = parse(doc)
        res = report.analyse(rows, 'tied', sim, effects=EFFECTS)
        report.write_report(res, tmp_path / n, n, sim, time.time() - t0)
        out[name] = res
        assert (tmp_path / n / 'report.md').exists()
    assert not sim.failures, sim.failures
    assert out['ci_null']['verdict'] == 'no significant gap', out['ci_null']['verdict']
    sh = out['ci_shape']
    assert sh['gap'] and sh['ranking'][0] == 'shape', (sh['verdict'], sh['ranking'])
    assert sh['attributed']
    assert sh['heldout']['gap_after'] < sh['heldout']['gap_before']
    print('CI gap test: %d simulations, %.0f s' % (sim.simulated, time.time() - t0))
