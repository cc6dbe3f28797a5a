"""Bottomless conical-cylinder lift: the repose-angle test of paper 1.

A stainless-steel frustum (small opening at the bottom) stands on a 300 x 300 mm plate; it is filled
statically with seed clumps that settle under gravity; then it is lifted vertically at `lift_speed`
until every seed has left it; the pile is run to rest (kinetic-energy criterion) and measured with
both repose-angle estimators (repose_angle.py).
The rest phase ends on the pile (``rest_basis='pile'``: only seeds touching another seed count, not the
rattlers rolling away on the plate) or on every seed (``'all'``); a run of either basis also measures the
pile when the other criterion would have stopped it (``rest_alternative``), so the two are compared on the
same piles.
With ``checkpoint_every_sim_s > 0`` the run saves its state at that simulated-time period and, started
again, resumes from the last checkpoint (checkpoint.py); its result equals an uninterrupted run's.
Every run writes the seed poses of its settled fill, just before the lift, to ``<output>_fill.npz``; a run
with ``fill_from`` set to such a file starts from those poses instead of a fresh lattice fill and settles
them under its own contact parameters for ``refill_min_time`` (and to the static criterion) before the
lift: fill reuse across the runs of a design (seeddem/fill_reuse.py measures what it costs in degrees).
Run: yade -n -x cylinder_lift.py params.json
"""
import sys, os, math, time
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import sceneio
from sceneio import read_params, write_result, fail, progress
P = read_params('cylinder_lift')
t_start = time.time()

import numpy as np
from yade import O, Vector3, Quaternion, utils, geom, TranslationEngine, InteractionLoop, Sphere
import contact_laws, seedclumps, repose_angle, checkpoint

CK = checkpoint.Checkpoints(P)
if CK.on and (P['law'] != 'hertz_mindlin' or P['cohesion_bond'] > 0):
    fail(P, 'checkpoint_every_sim_s: checkpoints need law hertz_mindlin without cohesion (the linear law\'s '
            'rolling moments and the cohesion forces live in Python and are not saved); got law %s, '
            'cohesion_bond %g' % (P['law'], P['cohesion_bond']))
rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))

R_BOT, R_TOP, H = P['cone_bottom_diameter'] / 2, P['cone_top_diameter'] / 2, P['cone_height']
hp = P['plate_size'] / 2
sph = T['_spheres']
reach = float(np.max(np.linalg.norm(sph[:, :3], axis=1) + sph[:, 3]))
scale_max = 1 + 3 * P['size_sd']


def cone_radius(z):
    return R_BOT + (R_TOP - R_BOT) * min(max(z, 0.0), H) / H


# S: the run's Python state: everything a checkpoint must carry besides the YADE scene (JSON-able; the
# sets `lost` and the creation poses are converted at a checkpoint)
S = {'phase': 'fill', 'phase_t0': 0.0, 'phase_wall_s': 0.0, 'phases': {}, 'trace': [], 'lost': set(),
     'struck': 0, 't_python': 0.0, 'engine_s': {}, 'python_engine_s': 0.0, 'final_rise': 0.0,
     'rest_alternative': None}


def build_scene():
    """The frustum, the plate and the seeds of a fresh run; fills S."""
    # The frustum as stacked rings: one 120 mm tall facet has an AABB overlapping hundreds of seeds
    # (YADE_NOTES §8: 3x slower per step); rings keep the surface identical with small AABBs.
    cone_ids = []
    n_rings = max(1, int(round(H / P['cone_ring_height'])))
    for k in range(n_rings):
        zb, zt = k * H / n_rings, (k + 1) * H / n_rings
        cone_ids += O.bodies.append(geom.facetCone(
            center=(0, 0, 0.5 * (zb + zt)), radiusTop=cone_radius(zt), radiusBottom=cone_radius(zb),
            height=zt - zb, segmentsNumber=P['cone_segments'], wallMask=4, material=C.wall_mat,
            color=(0.7, 0.7, 0.7), wire=True))
    O.bodies.append([
        utils.facet([(-hp, -hp, 0), (hp, -hp, 0), (hp, hp, 0)], material=C.wall_mat),
        utils.facet([(-hp, -hp, 0), (hp, hp, 0), (-hp, hp, 0)], material=C.wall_mat)])

    # static fill: seeds on a jittered lattice inside the frustum (and a temporary cylinder above it
    # when the requested seeds do not fit loosely in the cone), random orientations, settled by gravity;
    # or (fill_from) the poses of another run's settled fill.
    pitch = 2 * reach * scale_max * 1.02
    n_want = P['n_seeds']
    positions = []
    reused = None
    if P['fill_from']:
        try:
            with np.load(P['fill_from']) as F:
                reused = {k: F[k] for k in F.files}
        except (OSError, ValueError) as e:
            fail(P, 'fill_from: cannot read %s (%s)' % (P['fill_from'], e))
        if str(reused['template']) != T['name'] or int(reused['n_spheres']) != len(sph):
            fail(P, 'fill_from: %s holds %s seeds of %d spheres, this run uses %s (%d spheres)'
                 % (P['fill_from'], reused['template'], int(reused['n_spheres']), T['name'], len(sph)))
        n_want = 0                   # no lattice: the seeds come from the file
    z = reach * scale_max + 1e-4
    while len(positions) < n_want:
        r_allow = (cone_radius(z - reach) if z - reach < H else R_TOP) - reach * scale_max - 2e-4
        g = np.arange(-r_allow, r_allow + 1e-12, pitch)
        layer = [(x, y) for x in g for y in g if x * x + y * y <= r_allow * r_allow]
        rng.shuffle(layer)
        for x, y in layer[:n_want - len(positions)]:
            j = rng.uniform(-0.01, 0.01, 3) * pitch
            positions.append((x + j[0], y + j[1], z + j[2]))
        z += pitch
    extension_ids = []
    if z > H:   # a temporary straight cylinder on the brim holds the loose fill while it settles
        ext_h = z - H + pitch
        extension_ids = O.bodies.append(geom.facetCylinder(
            center=(0, 0, H + ext_h / 2), radius=R_TOP, height=ext_h, segmentsNumber=P['cone_segments'],
            wallMask=4, material=C.wall_mat, wire=True))
    cids, pose0 = [], {}   # pose0: clump id -> [template origin, orientation, clump centre, orientation, scale]

    def add_seed(pos, ori, s):
        cid = seedclumps.add_seed(T, Vector3(*pos), ori, C.seed_mat, scale=s, density=P['density_seed'],
                                  mass_basis=P['mass_basis'])
        C.prepare_clump(cid)
        st = O.bodies[cid].state
        pose0[cid] = [Vector3(*pos), ori, Vector3(st.pos), Quaternion(st.ori), s]
        cids.append(cid)

    if reused is None:
        for pos in positions:
            s = max(0.5, 1 + P['size_sd'] * rng.standard_normal()) if P['size_sd'] > 0 else 1.0
            add_seed(pos, seedclumps.random_orientation(rng), s)
    else:
        for pos, axis, angle, s in zip(reused['pos'], reused['axis'], reused['angle'], reused['scale']):
            add_seed(pos, Quaternion(Vector3(*axis), float(angle)), float(s))
    lift = TranslationEngine(ids=list(cone_ids), translationAxis=(0, 0, 1), velocity=P['lift_speed'],
                             label='lift', dead=True)
    O.engines = C.engines(kinematic=[lift], gravity=(0, 0, -9.81))
    O.dt = C.time_step(P['dt_factor'])
    O.trackEnergy = True
    mass_in = float(sum(O.bodies[c].state.mass for c in cids))
    S.update(cids=cids, pose0=pose0, cone_ids=list(cone_ids), extension_ids=list(extension_ids),
             mass_in=mass_in, m_seed=mass_in / len(cids), fill_from_reused=reused is not None)


def state_for_checkpoint():
    """S as JSON: sets as sorted lists, the creation poses as numbers, the law's counters added."""
    out = dict(S, lost=sorted(S['lost']))
    if 'pose0' in S:
        wxyz = lambda q: [q[3], q[0], q[1], q[2]]       # q[i] is x, y, z, w; Quaternion() takes w, x, y, z
        out['pose0'] = {str(c): [list(p0), wxyz(q), list(c0), wxyz(r), s] for c, (p0, q, c0, r, s) in S['pose0'].items()}
    out['law_counters'] = {'n_setup': C.n_setup, 'lever_stats': C.lever_stats,
                           'edem_limited': getattr(C, 'edem_limited', 0)}
    out['elapsed'] = sceneio.elapsed()[:2]
    return out


def restore_state(saved):
    S.update(saved)
    S['lost'] = set(saved['lost'])
    if 'pose0' in saved:
        S['pose0'] = {int(c): [Vector3(*p0), Quaternion(*q), Vector3(*c0), Quaternion(*r), s]
                      for c, (p0, q, c0, r, s) in saved['pose0'].items()}
    lc = S.pop('law_counters')
    C.n_setup, C.lever_stats = lc['n_setup'], lc['lever_stats']
    if C.rolling == 'edem_standard':
        C.edem_limited = lc['edem_limited']
    wall, cpu = S.pop('elapsed')
    sceneio.PRIOR.update(wall_s=wall, cpu_s=cpu, segments=sceneio.PRIOR['segments'] + saved.get('processes', 1))
    S['processes'] = sceneio.PRIOR['segments']


saved = CK.resume()             # O.load of the last checkpoint, if this run has one
if saved is None:
    C = contact_laws.build(P)
    build_scene()
    S['processes'] = 1
else:
    C = contact_laws.build(P, reuse_materials=True)
    C.rebind()
    restore_state(saved)
O.timingEnabled = True      # per-engine exec times: the share of wall time outside the C++ engines
t_setup = time.time() - t_start
lift = energy_laws = None


def bind_engines():
    """The engines we reach into, looked up in O.engines (new objects after every O.load)."""
    global lift, energy_laws
    lift = [e for e in O.engines if e.label == 'lift'][0]
    # the law books its own energies (elastic, damping, friction) so the balance can be checked: in the
    # fill no external work is done, so gravity's work must equal kinetic + stored + dissipated
    energy_laws = [law for eng in O.engines if isinstance(eng, InteractionLoop)
                   for law in eng.lawDispatcher.functors if hasattr(law, 'calcEnergy')]


bind_engines()
if saved is None:
    for law in energy_laws:
        law.calcEnergy = True


def law_energy():
    """Energies the Mindlin law books itself (not in O.energy): stored and dissipated, J."""
    out = {}
    for law in energy_laws:
        out['normal_elastic'] = out.get('normal_elastic', 0.0) + law.normElastEnergy()
        for k in ('shearEnergy', 'frictionDissipation', 'normDampDissip', 'shearDampDissip'):
            out[k] = out.get(k, 0.0) + float(getattr(law, k))
    return out


def bank_engine_times():
    """Add the engines' exec times to S (O.load resets them)."""
    for eng in O.engines:
        name = eng.label or type(eng).__name__
        S['engine_s'][name] = S['engine_s'].get(name, 0.0) + eng.execTime * 1e-9
        if type(eng).__name__ == 'PyRunner':      # every PyRunner is Python: per-contact, rolling, cohesion
            S['python_engine_s'] += eng.execTime * 1e-9
        eng.execTime = 0


print('cylinder_lift: %d seeds of %d spheres, dt = %.3g s, law %s%s' % (
    len(S['cids']), len(sph), O.dt, P['law'],
    '' if saved is None else ', resumed at t = %.4f s (%s)' % (O.time, S['phase'])))
if P['vtk_dir'] and saved is None:
    from yade import VTKRecorder
    os.makedirs(P['vtk_dir'], exist_ok=True)
    O.engines = O.engines + [VTKRecorder(fileName=os.path.join(P['vtk_dir'], 'lift-'),
                                         recorders=['spheres', 'facets', 'velocity', 'clumpId'],
                                         iterPeriod=max(1, int(0.05 / O.dt)))]
    bind_engines()

# "static": rms clump speed below rest_speed (YADE_NOTES §8: max speed is dominated by rattlers)
ke_static = 0.5 * S['m_seed'] * P['rest_speed'] ** 2
t_wall0 = time.time()


def timed(f):
    """Wall time of f counted as this script's Python, outside YADE's engines."""
    def g(*a):
        t_in = time.time()
        try:
            return f(*a)
        finally:
            S['t_python'] += time.time() - t_in
    return g


def pile_seeds():
    """Clump ids of the seeds touching another seed: the pile, without the loners on the plate."""
    info, out = C._info, set()
    for i in O.interactions.all(True):
        a, b = info(i.id1), info(i.id2)
        if a[0] == C.seed_mat and b[0] == C.seed_mat and a[2] >= 0 and b[2] >= 0 and a[2] != b[2]:
            out.add(a[2])
            out.add(b[2])
    return out


def trimmed_ke(mv2):
    """Mean kinetic energy per seed of all but the fastest ``rest_trim`` fraction."""
    mv2 = sorted(mv2)
    n_trim = int(P['rest_trim'] * len(mv2))
    kept = mv2[:len(mv2) - n_trim] if n_trim else mv2
    return 0.5 * sum(kept) / max(1, len(kept)), n_trim


@timed
def step_state(phase):
    """Drop seeds that left the plate; return (ke, vmax, ke_pile, n_pile): ke is the mean kinetic energy
    per seed of all but the fastest ``rest_trim`` fraction (the static criterion: one rattler rocking on
    its undamped rolling spring at 5 cm/s holds a pile of 1000 seeds above 1 mm/s rms, for 0.1-0.2 s of
    simulated rest in the quick fills measured); ke_pile the same over the seeds touching another seed
    (computed in the rest phase only, else None)."""
    out, mv2, vmax = [], {}, 0.0
    lost = S['lost']
    for c in S['cids']:
        if c in lost:
            continue
        s = O.bodies[c].state
        p = s.pos
        if abs(p[0]) > hp or abs(p[1]) > hp or p[2] < -0.02:   # left the plate or the domain
            out.append(c)
            continue
        v = s.vel.norm()
        mv2[c] = s.mass * v * v
        vmax = max(vmax, v)
    for c in out:
        lost.add(c)
        O.bodies.erase(c, True)
    n = len(mv2)
    ke, n_trim = trimmed_ke(list(mv2.values()))
    ke_all = 0.5 * sum(mv2.values()) / max(1, n)
    ke_pile = n_pile = None
    if phase == 'rest':
        pile = pile_seeds()
        n_pile = len(pile)
        ke_pile = trimmed_ke([v for c, v in mv2.items() if c in pile])[0] if pile else 0.0
    S['trace'].append([O.time, phase, ke, vmax, cone_rise(), len(O.interactions),
                       {k: float(e) for k, e in O.energy.items()} if O.trackEnergy else {}, ke_all, n_trim,
                       ke_pile, n_pile])
    if not (math.isfinite(ke) and math.isfinite(vmax)):
        fail(P, 'nan: non-finite velocities at t=%.4f s (%s)' % (O.time, phase), trace=S['trace'][-20:])
    if vmax > P['explode_speed']:
        fail(P, 'explosion: a seed reached %.2f m/s at t=%.4f s (%s); time step too large?'
             % (vmax, O.time, phase), trace=S['trace'][-20:])
    if P['max_wall_s'] and time.time() - t_wall0 > P['max_wall_s']:
        fail(P, 'timeout: wall time above max_wall_s=%g s in %s' % (P['max_wall_s'], phase))
    return ke, vmax, ke_pile, n_pile


def cone_rise():
    return O.bodies[S['cone_ids'][0]].state.displ()[2] if S['cone_ids'] else S['final_rise']


@timed
def seeds_in_cone():
    """Seeds whose centre is inside the (lifted) frustum."""
    zc = cone_rise()
    n = 0
    for c in S['cids']:
        if c in S['lost']:
            continue
        p = O.bodies[c].state.pos
        zl = p[2] - zc
        if 0 <= zl <= H and math.hypot(p[0], p[1]) < cone_radius(zl):
            n += 1
    return n


def live_spheres():
    live = set(c for c in S['cids'] if c not in S['lost'])
    return np.array([[b.state.pos[0], b.state.pos[1], b.state.pos[2], b.shape.radius, b.clumpId]
                     for b in O.bodies if b is not None and isinstance(b.shape, Sphere) and b.clumpId in live])


def checkpoint_now():
    bank_engine_times()
    CK.save(state_for_checkpoint(), S['phase'])
    bind_engines()


def run_phase(phase, t_min, t_max, done, on_check=None):
    """Run in chunks of check_interval from S['phase_t0'] until done(ke, vmax, ke_pile) (after t_min) or
    t_max; checkpoint between chunks when due. Returns 'criterion' or 'time_limit'."""
    chunk = max(1, int(round(P['check_interval'] / O.dt)))
    tw = time.time()
    while True:
        O.run(chunk, True)
        ke, vmax, ke_pile, n_pile = step_state(phase)
        progress('%s t=%.3f s ke/seed=%.2e J vmax=%.3f m/s%s' % (
            phase, O.time, ke, vmax, '' if ke_pile is None else ' pile %d seeds ke/seed=%.2e J' % (n_pile, ke_pile)))
        if on_check is not None:
            on_check(ke, ke_pile)
        end = None
        if O.time - S['phase_t0'] >= t_min and done(ke, vmax, ke_pile):
            end = 'criterion'
        elif O.time - S['phase_t0'] >= t_max:
            end = 'time_limit'
        if end:
            S['phase_wall_s'] += time.time() - tw
            return end
        if CK.due():
            S['phase_wall_s'] += time.time() - tw
            checkpoint_now()
            tw = time.time()


def start_phase(phase):
    S['phase'], S['phase_t0'], S['phase_wall_s'] = phase, O.time, 0.0


def end_phase(phase, end, **extra):
    S['phases'][phase] = dict({'sim_s': O.time - S['phase_t0'], 'wall_s': S['phase_wall_s'], 'end': end}, **extra)


def seed_pose(c):
    """(template origin, template orientation) of clump c now: its rotation since creation applied to both."""
    p0, r0, c0, q0, _ = S['pose0'][c]
    st = O.bodies[c].state
    q = st.ori * q0.conjugate()
    return st.pos + q * (p0 - c0), q * r0


def finish_fill():
    """Energy balance of the fill, strike-off at the brim, the settled fill's poses (fill_npz)."""
    fill_energy = {k: float(e) for k, e in O.energy.items()}
    fill_energy.update(law_energy())
    # sum of all booked terms: 0 when the laws inject nothing (YADE books gravWork with the sign that
    # makes the total conserved); relative to the work gravity did on the seeds
    S['energy_balance'] = {
        'fill_terms_J': fill_energy, 'fill_total_J': sum(fill_energy.values()),
        'fill_total_rel': sum(fill_energy.values()) / max(1e-30, abs(fill_energy.get('gravWork', 0.0))),
        'law_books_energy': any(k not in ('gravWork', 'kinetic') for k in fill_energy)}
    if P['track_energy'] == 'fill':    # the balance is taken; the energy books cost ~9 % of a step
        O.trackEnergy = False
        for law in energy_laws:
            law.calcEnergy = False
    # strike off seeds above the brim (cone filled to the brim), then remove the temporary cylinder
    if S['extension_ids']:
        for c in S['cids']:
            if c not in S['lost'] and O.bodies[c].state.pos[2] > H:
                S['lost'].add(c)       # not lost: never part of the test; subtract from the mass put in
                S['mass_in'] -= O.bodies[c].state.mass
                O.bodies.erase(c, True)
        S['struck'] = len(S['lost'])
        S['lost'] = set()
        S['cids'] = [c for c in S['cids'] if O.bodies[c] is not None]
        for i in S['extension_ids']:
            O.bodies.erase(i)
        S['extension_ids'] = []
    cids = S['cids']
    S['fill_height'] = max(O.bodies[c].state.pos[2] for c in cids) + reach
    S['n_fill'] = len(cids)
    S['fill_bulk_density'] = fill_bulk_density()
    # the settled fill's seed poses, for runs that reuse it (fill_from)
    fill_npz = os.path.splitext(P['output'])[0] + '_fill.npz'
    os.makedirs(os.path.dirname(os.path.abspath(fill_npz)), exist_ok=True)
    poses = [seed_pose(c) for c in cids]
    axis_angle = [r.toAxisAngle() for _, r in poses]
    with open(fill_npz + '.tmp', 'wb') as f:
        np.savez(f, pos=np.array([[p[0], p[1], p[2]] for p, _ in poses]),
                 axis=np.array([[a[0][0], a[0][1], a[0][2]] for a in axis_angle]),
                 angle=np.array([a[1] for a in axis_angle]),
                 scale=np.array([S['pose0'][c][4] for c in cids]),
                 template=T['name'], n_spheres=len(sph), source=P['output'])
    os.replace(fill_npz + '.tmp', fill_npz)
    del S['pose0']                     # not needed after the fill: keeps later checkpoints small


def fill_bulk_density():
    """Seed mass below the fill's top over the frustum volume up to there, kg/m3 (to the brim: the cone's
    own volume). Top: the mean height of the highest seed centres within 2 reach of it, plus reach."""
    zs = np.array([O.bodies[c].state.pos[2] for c in S['cids']])
    top = min(H, float(np.mean(zs[zs > zs.max() - 2 * reach])) + reach)
    r1 = cone_radius(top)
    vol = math.pi * top / 3 * (R_BOT ** 2 + R_BOT * r1 + r1 ** 2)
    m = sum(O.bodies[c].state.mass for c in S['cids'] if O.bodies[c].state.pos[2] <= top)
    return m / vol


# --- the phases; a resumed run enters at its checkpoint's phase
if S['phase'] == 'fill':
    end = run_phase('fill', P['fill_min_time'] if not S['fill_from_reused'] else P['refill_min_time'],
                    P['fill_max_time'], lambda ke, v, kp: ke < ke_static)
    end_phase('fill', end)
    if end != 'criterion':
        fail(P, 'fill not static: kinetic energy per seed %.2e J above %.2e J after %.2f s'
             % (S['trace'][-1][2], ke_static, O.time), trace=S['trace'])
    finish_fill()
    start_phase('lift')
    lift.dead = False

if S['phase'] == 'lift':
    # lift until every seed has left the cone (or the cone has risen to max_lift: jammed)
    end = run_phase('lift', 0.0, P['max_lift'] / P['lift_speed'],
                    lambda ke, v, kp: cone_rise() > 2 * reach and seeds_in_cone() == 0)
    lift.dead = True
    S['n_jammed'] = seeds_in_cone()
    end_phase('lift', end, rise_m=cone_rise())
    if S['n_jammed']:
        fail(P, 'jammed: %d of %d seeds still in the cone after a %.0f mm rise'
             % (S['n_jammed'], S['n_fill'], 1e3 * cone_rise()), trace=S['trace'])
    S['final_rise'] = cone_rise()
    for i in S['cone_ids']:             # out of the way: the pile must not touch it again
        O.bodies.erase(i)
    S['cone_ids'] = []
    start_phase('rest')

if S['phase'] == 'rest':
    # the pile to rest. The other basis's criterion is watched too: where it would have stopped the run,
    # the pile is measured (rest_alternative), so each run compares the two criteria on its own pile.
    other = 'all' if P['rest_basis'] == 'pile' else 'pile'

    def ke_of(basis, ke, ke_pile):
        return ke_pile if basis == 'pile' else ke

    def watch_other(ke, ke_pile):
        if (S['rest_alternative'] is None and O.time - S['phase_t0'] >= P['rest_min_time']
                and ke_of(other, ke, ke_pile) < ke_static):
            t_in = time.time()
            try:
                m = repose_angle.measure_pile(live_spheres()[:, :4])
                S['rest_alternative'] = {'basis': other, 'rest_sim_s': O.time - S['phase_t0'],
                                         'repose_angle_deg': m['repose_angle_deg'],
                                         'repose_angle_surface_deg': m.get('repose_angle_surface_deg')}
            except ValueError as e:
                S['rest_alternative'] = {'basis': other, 'rest_sim_s': O.time - S['phase_t0'], 'error': str(e)}
            S['t_python'] += time.time() - t_in

    end = run_phase('rest', P['rest_min_time'], P['rest_max_time'],
                    lambda ke, v, kp: ke_of(P['rest_basis'], ke, kp) < ke_static, on_check=watch_other)
    end_phase('rest', end, basis=P['rest_basis'])
    if end != 'criterion':
        fail(P, 'pile not static: kinetic energy per seed (%s) %.2e J above %.2e J after %.2f s of rest'
             % (P['rest_basis'], S['trace'][-1][2 if P['rest_basis'] == 'all' else 9], ke_static,
                O.time - S['phase_t0']), trace=S['trace'])

t_measure0 = time.time()
Sp = live_spheres()
pile_csv = os.path.splitext(P['output'])[0] + '_pile.csv'
os.makedirs(os.path.dirname(os.path.abspath(pile_csv)), exist_ok=True)   # yade-batch: fresh cwd
tmp = pile_csv + '.tmp'
np.savetxt(tmp, Sp, delimiter=',', header='x,y,z,r,clump', comments='', fmt=['%.7e'] * 4 + ['%d'])
os.replace(tmp, pile_csv)
try:
    M = repose_angle.measure_pile(Sp[:, :4])
except ValueError as e:
    fail(P, 'measurement: %s' % e)

live = [c for c in S['cids'] if c not in S['lost']]
mass_pile = float(sum(O.bodies[c].state.mass for c in live))
t_run_end = time.time()
bank_engine_times()
engine_s, python_engine_s = S['engine_s'], S['python_engine_s']
cxx_s = sum(engine_s.values()) - python_engine_s
total_s = sceneio.elapsed()[0]
timing = {'setup_s': t_setup, 'engines_s': engine_s, 'python_in_engines_s': python_engine_s,
          'cxx_engines_s': cxx_s, 'python_checks_s': S['t_python'], 'measure_and_io_s': t_run_end - t_measure0,
          'checkpoint_s': CK.saved_s, 'total_s': total_s,
          # everything that is not YADE's C++ engines: set-up, our PyRunner, checks, measurement, I/O
          'outside_engine_share': max(0.0, total_s - cxx_s) / max(1e-9, total_s),
          'python_share': (python_engine_s + S['t_python'] + (t_run_end - t_measure0)) / max(1e-9, total_s)}
res = dict(M)
trace = S['trace']
res.update({
    'seed_mass_in_g': 1e3 * S['mass_in'], 'mass_in_pile_g': 1e3 * mass_pile,
    'mass_lost_g': 1e3 * (S['mass_in'] - mass_pile), 'n_seeds_in': S['n_fill'], 'n_seeds_lost': len(S['lost']),
    'n_struck_off': S['struck'], 'fill_height_m': S['fill_height'], 'n_jammed': S['n_jammed'],
    'fill_bulk_density_kg_m3': S['fill_bulk_density'],
    'phases': S['phases'], 'template': T['name'], 'n_spheres_per_seed': int(len(sph)),
    'contact_law': C.describe(), 'pile_csv': pile_csv, 'fill_npz': os.path.splitext(P['output'])[0] + '_fill.npz',
    'fill_source': P['fill_from'] or 'fresh', 'fill_sim_s': S['phases']['fill']['sim_s'],
    # per check: t, phase, ke per seed (criterion: fastest rest_trim fraction left out), max speed, cone rise,
    # interactions, O.energy terms (fill only unless track_energy='all'), ke per seed of all seeds, seeds left
    # out, ke per seed of the pile (seeds touching a seed, rest phase only), seeds in the pile
    'energy_trace': trace,
    'n_rattlers_left_out': trace[-1][8],
    'rest_alternative': S['rest_alternative'],
    'ke_static_per_seed_J': ke_static, 'energy_balance': S['energy_balance'], 'timing': timing,
    'checkpoints': CK.describe(),
    'steps_per_s': O.iter / max(1e-9, sum(ph['wall_s'] for ph in S['phases'].values())),
})
write_result(P, res)
CK.finish()
