"""Measure e_clump(e_contact) for each contact law and clump template; write restitution_calibration.json.

contact_laws' restitution_basis 'clump' inverts this curve, so that the orientation-mean rebound
e = sqrt(H/h0) of a seed clump dropped 500 mm on steel equals the requested e.
For every (law, template, e_contact) it runs single_drop.py (restitution_basis 'contact',
e_seed_wall = e_contact, n stratified orientations) and records the mean rebound.
Re-run whenever a template is regenerated (contact_laws warns when the sphere set differs).

Run (stdlib only; calls YADE one job at a time):
    /usr/bin/python3.11 yade_scripts/calibrate_restitution.py geometry/templates/paper1_fit4.json ...
        [--laws hertz_mindlin,linear] [--n 64] [--modulus-scales 0.001,0.01,0.1,1] [--seed 1] [--out FILE]
The curve depends on modulus_scale (contact duration against the seed's tumbling: e_clump of paper1_fit8 at
e_contact 0.5 is 0.346 at 0.01 and 0.322 at 0.1), hardly on mus (0.345/0.346/0.357 for 0.3/0.56/0.8), so it is
tabulated per modulus_scale and interpolated in log(modulus_scale) by contact_laws.
"""
import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
E_GRID = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)
SCALES = (0.001, 0.01, 0.1, 1.0)


def run_drop(params, yade='yade', timeout=3600):
    with tempfile.TemporaryDirectory() as d:
        pj = os.path.join(d, 'p.json')
        params = dict(params, output=os.path.join(d, 'r.json'))
        with open(pj, 'w') as f:
            json.dump(params, f)
        r = subprocess.run([yade, '-j1', '-n', '-x', os.path.join(HERE, 'single_drop.py'), pj],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout, text=True)
        try:
            with open(params['output']) as f:
                res = json.load(f)
        except OSError:
            raise RuntimeError('single_drop failed (rc %d): %s' % (r.returncode, r.stdout[-2000:]))
        if res.get('status') != 'done':
            raise RuntimeError('single_drop failed: %s' % res.get('reason'))
        return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('templates', nargs='+')
    ap.add_argument('--laws', default='hertz_mindlin,linear')
    ap.add_argument('--n', type=int, default=64, help='stratified orientations per point')
    ap.add_argument('--modulus-scales', default=','.join(str(x) for x in SCALES))
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--out', default=os.path.join(HERE, 'restitution_calibration.json'))
    a = ap.parse_args(argv)
    try:
        with open(a.out) as f:
            table = json.load(f)
    except OSError:
        table = {}
    table.setdefault('_about', 'e_clump(e_contact): orientation-mean rebound sqrt(H/h0) of the seed clump '
                              'dropped 500 mm on steel, measured by calibrate_restitution.py (single_drop.py)')
    import contact_laws
    scales = [float(x) for x in a.modulus_scales.split(',')]
    for law in a.laws.split(','):
        for tp in a.templates:
            with open(tp) as f:
                tmpl = json.load(f)
            name, sig = contact_laws.template_key(tmpl)
            curves = []
            for ms in scales:
                rows = []
                for ec in E_GRID:
                    res = run_drop({'law': law, 'template': tp, 'restitution_basis': 'contact', 'e_seed_wall': ec,
                                    'n_orientations': a.n, 'orientations': 'stratified', 'seed': a.seed,
                                    'modulus_scale': ms, 'fidelity': 'smoke'})
                    rows.append((ec, res['e_rebound_mean'], res['e_rebound_sd'], res['e_velocity_mean']))
                    print('%s %s modulus_scale %g e_contact %.2f -> e_clump %.4f (sd %.4f, velocity ratio %.4f) %.1f s'
                          % (law, name, ms, ec, rows[-1][1], rows[-1][2], rows[-1][3], res['wall_time_s']), flush=True)
                curves.append({'modulus_scale': ms, 'e_contact': [r[0] for r in rows], 'e_clump': [r[1] for r in rows],
                               'e_clump_sd': [r[2] for r in rows], 'e_velocity': [r[3] for r in rows]})
            pl = res['contact_law']['pairs']
            table.setdefault(law, {})[name] = {
                'template': tp, 'signature': sig, 'n_orientations': a.n, 'seed': a.seed, 'curves': curves,
                'made_with': {'script': 'yade_scripts/calibrate_restitution.py', 'scene': 'single_drop',
                              'drop_height_m': res['params']['drop_height'], 'wall': 'steel',
                              'mus_seed_wall': pl['seed_steel']['mus'], 'mur_seed_wall': pl['seed_steel']['mur'],
                              'krot_before_scale_N_m_rad': res['params']['krot'],
                              'dt_factor': res['params']['dt_factor']},
                'date': datetime.date.today().isoformat(),
            }
            tmp = a.out + '.tmp'
            with open(tmp, 'w') as f:
                json.dump(table, f, indent=1, sort_keys=True)
                f.write('\n')
            os.replace(tmp, a.out)


if __name__ == '__main__':
    main()
