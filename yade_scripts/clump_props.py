"""Build one clump from each given template and report its mass and principal inertia as YADE
holds them, against the mesh's values (1083 kg/m3 x mesh volume; the mesh's principal moments).

Run: yade -n -x clump_props.py params.json   (params: templates = comma-separated paths)
"""
import sys, os
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail
P = read_params('clump_props')

import numpy as np
from yade import O, FrictMat, Vector3
import seedclumps

rng = np.random.default_rng(P['seed'])
mat = O.materials.append(FrictMat(density=P['density_seed'], young=1e7, poisson=0.3))
rows = []
for path in [p for p in P['templates'].split(',') if p]:
    try:
        t = seedclumps.load_template(path)
    except seedclumps.TemplateError as e:
        fail(P, 'template: %s' % e)
    ori = seedclumps.random_orientation(rng)
    cid = seedclumps.add_seed(t, Vector3(0, 0, 0), ori, mat, density=P['density_seed'])
    c = O.bodies[cid]
    m_target, I_target = seedclumps.seed_mass_props(t, 1.0, P['density_seed'])
    I_yade = sorted(c.state.inertia[i] for i in range(3))
    rows.append({
        'template': t['name'], 'n_spheres': len(t['_spheres']),
        'mass_kg': c.state.mass, 'mass_target_kg': m_target,
        'inertia_kg_m2': I_yade, 'inertia_target_kg_m2': sorted(float(v) for v in I_target),
        'n_members': len(c.shape.members),
    })
    O.bodies.erase(cid, True)
write_result(P, {'clumps': rows})
