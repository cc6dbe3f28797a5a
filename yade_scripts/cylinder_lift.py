"""Bottomless conical-cylinder lift: the repose-angle test of paper 1.

A stainless-steel frustum (small opening at the bottom) stands on a 300 x 300 mm plate; it is filled
statically with seed clumps that settle under gravity; then it is lifted vertically at `lift_speed`
until every seed has left it; the pile is run to rest (kinetic-energy criterion) and measured with
both repose-angle estimators (repose_angle.py).
Every run writes the seed poses of its settled fill, just before the lift, to ``<output>_fill.npz``; a run
with ``fill_from`` set to such a file starts from those poses instead of a fresh lattice fill and settles
them under its own contact parameters for ``refill_min_time`` (and to the static criterion) before the
lift: fill reuse across the runs of a design (seeddem/fill_reuse.py measures what it costs in degrees).
Run: yade -n -x cylinder_lift.py params.json
"""
import sys, os, math, time
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail, progress
P = read_params('cylinder_lift')
t_start = time.time()

import numpy as np
from yade import O, Vector3, Quaternion, utils, geom, TranslationEngine, InteractionLoop, Sphere
import contact_laws, seedclumps, repose_angle

rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))
C = contact_laws.build(P)

R_BOT, R_TOP, H = P['cone_bottom_diameter'] / 2, P['cone_top_diameter'] / 2, P['cone_height']


def cone_radius(z):
    return R_BOT + (R_TOP - R_BOT) * min(max(z, 0.0), H) / H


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
hp = P['plate_size'] / 2
plate_ids = O.bodies.append([
    utils.facet([(-hp, -hp, 0), (hp, -hp, 0), (hp, hp, 0)], material=C.wall_mat),
    utils.facet([(-hp, -hp, 0), (hp, hp, 0), (-hp, hp, 0)], material=C.wall_mat)])

# --- static fill: seeds on a jittered lattice inside the frustum (and a temporary cylinder above it
# when the requested seeds do not fit loosely in the cone), random orientations, settled by gravity;
# or (fill_from) the poses of another run's settled fill.
sph = T['_spheres']
reach = float(np.max(np.linalg.norm(sph[:, :3], axis=1) + sph[:, 3]))
scale_max = 1 + 3 * P['size_sd']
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
top_needed = z
if top_needed > H:   # a temporary straight cylinder on the brim holds the loose fill while it settles
    ext_h = top_needed - H + pitch
    extension_ids = O.bodies.append(geom.facetCylinder(
        center=(0, 0, H + ext_h / 2), radius=R_TOP, height=ext_h, segmentsNumber=P['cone_segments'],
        wallMask=4, material=C.wall_mat, wire=True))
cids = []
pose0 = {}       # clump id -> (template origin, template orientation, clump centre, clump orientation, size scale)
#                  at creation


def add_seed(pos, ori, s):
    cid = seedclumps.add_seed(T, Vector3(*pos), ori, C.seed_mat, scale=s, density=P['density_seed'],
                              mass_basis=P['mass_basis'])
    C.prepare_clump(cid)
    st = O.bodies[cid].state
    pose0[cid] = (Vector3(*pos), ori, Vector3(st.pos), Quaternion(st.ori), s)
    cids.append(cid)


def seed_pose(c):
    """(template origin, template orientation) of clump c now: its rotation since creation applied to both."""
    p0, r0, c0, q0, _ = pose0[c]
    st = O.bodies[c].state
    q = st.ori * q0.conjugate()
    return st.pos + q * (p0 - c0), q * r0


if reused is None:
    for pos in positions:
        s = max(0.5, 1 + P['size_sd'] * rng.standard_normal()) if P['size_sd'] > 0 else 1.0
        add_seed(pos, seedclumps.random_orientation(rng), s)
else:
    for pos, axis, angle, s in zip(reused['pos'], reused['axis'], reused['angle'], reused['scale']):
        add_seed(pos, Quaternion(Vector3(*axis), float(angle)), float(s))
mass_in = float(sum(O.bodies[c].state.mass for c in cids))

lift = TranslationEngine(ids=list(cone_ids), translationAxis=(0, 0, 1), velocity=P['lift_speed'],
                         label='lift', dead=True)
O.engines = C.engines(kinematic=[lift], gravity=(0, 0, -9.81))
O.dt = C.time_step(P['dt_factor'])
O.trackEnergy = True
O.timingEnabled = True      # per-engine exec times: the share of wall time outside the C++ engines
t_setup = time.time() - t_start
# let the law book its own energies (elastic, damping, friction) so the balance can be checked:
# in the fill no external work is done, so gravity's work must equal kinetic + stored + dissipated.
energy_laws = [law for eng in O.engines if isinstance(eng, InteractionLoop)
               for law in eng.lawDispatcher.functors if hasattr(law, 'calcEnergy')]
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
print('cylinder_lift: %d seeds of %d spheres, dt = %.3g s, law %s' % (len(cids), len(sph), O.dt, P['law']))
if P['vtk_dir']:
    from yade import VTKRecorder
    os.makedirs(P['vtk_dir'], exist_ok=True)
    O.engines = O.engines + [VTKRecorder(fileName=os.path.join(P['vtk_dir'], 'lift-'),
                                         recorders=['spheres', 'facets', 'velocity', 'clumpId'],
                                         iterPeriod=max(1, int(0.05 / O.dt)))]

m_seed = mass_in / len(cids)
# "static": rms clump speed below rest_speed (YADE_NOTES §8: max speed is dominated by rattlers)
ke_static = 0.5 * m_seed * P['rest_speed'] ** 2
t_wall0 = time.time()
t_python = [0.0]    # wall time in this script's checks between O.run chunks (not in YADE's engines)
trace = []          # rows: see 'energy_trace' in the result below
lost = set()


def step_state(phase):
    t_in = time.time()
    try:
        return _step_state(phase)
    finally:
        t_python[0] += time.time() - t_in


def _step_state(phase):
    """Drop seeds that left the plate; return (ke, vmax): ke is the mean kinetic energy per seed of all
    but the fastest ``rest_trim`` fraction (the static criterion: one rattler rocking on its undamped
    rolling spring at 5 cm/s holds a pile of 1000 seeds above 1 mm/s rms, for 0.1-0.2 s of simulated rest
    in the quick fills measured)."""
    out, mv2, vmax = [], [], 0.0
    for c in cids:
        if c in lost:
            continue
        s = O.bodies[c].state
        p = s.pos
        if abs(p[0]) > hp or abs(p[1]) > hp or p[2] < -0.02:   # left the plate or the domain
            out.append(c)
            continue
        v = s.vel.norm()
        mv2.append(s.mass * v * v)
        vmax = max(vmax, v)
    for c in out:
        lost.add(c)
        O.bodies.erase(c, True)
    n = len(mv2)
    mv2.sort()
    n_trim = int(P['rest_trim'] * n)
    kept = mv2[:n - n_trim] if n_trim else mv2
    ke = 0.5 * sum(kept) / max(1, len(kept))
    ke_all = 0.5 * sum(mv2) / max(1, n)
    rise = cone_rise()
    trace.append([O.time, phase, ke, vmax, rise, len(O.interactions),
                  {k: float(e) for k, e in O.energy.items()} if O.trackEnergy else {}, ke_all, n_trim])
    if not (math.isfinite(ke) and math.isfinite(vmax)):
        fail(P, 'nan: non-finite velocities at t=%.4f s (%s)' % (O.time, phase), trace=trace[-20:])
    if vmax > P['explode_speed']:
        fail(P, 'explosion: a seed reached %.2f m/s at t=%.4f s (%s); time step too large?'
             % (vmax, O.time, phase), trace=trace[-20:])
    if P['max_wall_s'] and time.time() - t_wall0 > P['max_wall_s']:
        fail(P, 'timeout: wall time above max_wall_s=%g s in %s' % (P['max_wall_s'], phase))
    return ke, vmax


def cone_rise():
    return O.bodies[cone_ids[0]].state.displ()[2] if cone_ids else final_rise[0]


final_rise = [0.0]


def seeds_in_cone():
    """Seeds whose centre is inside the (lifted) frustum."""
    t_in = time.time()
    try:
        return _seeds_in_cone()
    finally:
        t_python[0] += time.time() - t_in


def _seeds_in_cone():
    zc = cone_rise()
    n = 0
    for c in cids:
        if c in lost:
            continue
        p = O.bodies[c].state.pos
        zl = p[2] - zc
        if 0 <= zl <= H and math.hypot(p[0], p[1]) < cone_radius(zl):
            n += 1
    return n


def run_phase(phase, t_min, t_max, done):
    chunk = max(1, int(round(P['check_interval'] / O.dt)))
    t0 = O.time
    while True:
        O.run(chunk, True)
        ke, vmax = step_state(phase)
        progress('%s t=%.3f s ke/seed=%.2e J vmax=%.3f m/s' % (phase, O.time, ke, vmax))
        if O.time - t0 >= t_min and done(ke, vmax):
            return 'criterion'
        if O.time - t0 >= t_max:
            return 'time_limit'


t_phase = {}
tw = time.time()
fill_end = run_phase('fill', P['fill_min_time'] if reused is None else P['refill_min_time'], P['fill_max_time'],
                     lambda ke, v: ke < ke_static)
t_phase['fill'] = {'sim_s': O.time, 'wall_s': time.time() - tw, 'end': fill_end}
fill_energy = {k: float(e) for k, e in O.energy.items()}
fill_energy.update(law_energy())
# sum of all booked terms: 0 when the laws inject nothing (YADE books gravWork with the sign that
# makes the total conserved); relative to the work gravity did on the seeds
energy_balance = {'fill_terms_J': fill_energy, 'fill_total_J': sum(fill_energy.values()),
                  'fill_total_rel': sum(fill_energy.values()) / max(1e-30, abs(fill_energy.get('gravWork', 0.0))),
                  'law_books_energy': any(k not in ('gravWork', 'kinetic') for k in fill_energy)}
if P['track_energy'] == 'fill':    # the balance is taken; the energy books cost ~9 % of a step
    O.trackEnergy = False
    for law in energy_laws:
        law.calcEnergy = False
if fill_end != 'criterion':
    fail(P, 'fill not static: kinetic energy per seed %.2e J above %.2e J after %.2f s'
         % (trace[-1][2], ke_static, O.time), trace=trace)
# strike off seeds above the brim (cone filled to the brim), then remove the temporary cylinder
if extension_ids:
    for c in cids:
        if c not in lost and O.bodies[c].state.pos[2] > H:
            lost.add(c)            # not lost: never part of the test; subtract from the mass put in
            mass_in -= O.bodies[c].state.mass
            O.bodies.erase(c, True)
    struck = len(lost)
    lost = set()
    cids = [c for c in cids if O.bodies[c] is not None]
    for i in extension_ids:
        O.bodies.erase(i)
else:
    struck = 0
fill_height = max(O.bodies[c].state.pos[2] for c in cids) + reach
n_fill = len(cids)
# the settled fill's seed poses, for runs that reuse it (fill_from)
fill_npz = os.path.splitext(P['output'])[0] + '_fill.npz'
os.makedirs(os.path.dirname(os.path.abspath(fill_npz)), exist_ok=True)
poses = [seed_pose(c) for c in cids]
axis_angle = [r.toAxisAngle() for _, r in poses]
with open(fill_npz + '.tmp', 'wb') as f:
    np.savez(f, pos=np.array([[p[0], p[1], p[2]] for p, _ in poses]),
             axis=np.array([[a[0][0], a[0][1], a[0][2]] for a in axis_angle]),
             angle=np.array([a[1] for a in axis_angle]),
             scale=np.array([pose0[c][4] for c in cids]),
             template=T['name'], n_spheres=len(sph), source=P['output'])
os.replace(fill_npz + '.tmp', fill_npz)

# --- lift until every seed has left the cone (or the cone has risen to max_lift: jammed)
tw = time.time()
t_lift0 = O.time
lift.dead = False
lift_end = run_phase('lift', 0.0, P['max_lift'] / P['lift_speed'],
                     lambda ke, v: cone_rise() > 2 * reach and seeds_in_cone() == 0)
lift.dead = True
n_jammed = seeds_in_cone()
t_phase['lift'] = {'sim_s': O.time - t_lift0, 'wall_s': time.time() - tw, 'end': lift_end,
                   'rise_m': cone_rise()}
if n_jammed:
    fail(P, 'jammed: %d of %d seeds still in the cone after a %.0f mm rise'
         % (n_jammed, n_fill, 1e3 * t_phase['lift']['rise_m']), trace=trace)
final_rise[0] = cone_rise()
for i in cone_ids:             # out of the way: the pile must not touch it again
    O.bodies.erase(i)
cone_ids = []

# --- pile to rest
tw = time.time()
t_rest0 = O.time
rest_end = run_phase('rest', P['rest_min_time'], P['rest_max_time'], lambda ke, v: ke < ke_static)
t_phase['rest'] = {'sim_s': O.time - t_rest0, 'wall_s': time.time() - tw, 'end': rest_end}
if rest_end != 'criterion':
    fail(P, 'pile not static: kinetic energy per seed %.2e J above %.2e J after %.2f s of rest'
         % (trace[-1][2], ke_static, O.time - t_rest0), trace=trace)

t_measure0 = time.time()
live = [c for c in cids if c not in lost]
S = np.array([[b.state.pos[0], b.state.pos[1], b.state.pos[2], b.shape.radius, b.clumpId]
              for b in O.bodies if b is not None and isinstance(b.shape, Sphere) and b.clumpId in set(live)])
pile_csv = os.path.splitext(P['output'])[0] + '_pile.csv'
os.makedirs(os.path.dirname(os.path.abspath(pile_csv)), exist_ok=True)   # yade-batch: fresh cwd
tmp = pile_csv + '.tmp'
np.savetxt(tmp, S, delimiter=',', header='x,y,z,r,clump', comments='', fmt=['%.7e'] * 4 + ['%d'])
os.replace(tmp, pile_csv)
try:
    M = repose_angle.measure_pile(S[:, :4])
except ValueError as e:
    fail(P, 'measurement: %s' % e)

mass_pile = float(sum(O.bodies[c].state.mass for c in live))
t_run_end = time.time()
engine_s, python_engine_s = {}, 0.0
for eng in O.engines:
    name = eng.label or type(eng).__name__
    engine_s[name] = engine_s.get(name, 0.0) + eng.execTime * 1e-9
    if type(eng).__name__ == 'PyRunner':      # every PyRunner is Python: per-contact, rolling, cohesion
        python_engine_s += eng.execTime * 1e-9
cxx_s = sum(engine_s.values()) - python_engine_s
total_s = t_run_end - t_start
timing = {'setup_s': t_setup, 'engines_s': engine_s, 'python_in_engines_s': python_engine_s,
          'cxx_engines_s': cxx_s, 'python_checks_s': t_python[0], 'measure_and_io_s': t_run_end - t_measure0,
          'total_s': total_s,
          # everything that is not YADE's C++ engines: set-up, our PyRunner, checks, measurement, I/O
          'outside_engine_share': max(0.0, total_s - cxx_s) / max(1e-9, total_s),
          'python_share': (python_engine_s + t_python[0] + (t_run_end - t_measure0)) / max(1e-9, total_s)}
res = dict(M)
res.update({
    'seed_mass_in_g': 1e3 * mass_in, 'mass_in_pile_g': 1e3 * mass_pile,
    'mass_lost_g': 1e3 * (mass_in - mass_pile), 'n_seeds_in': n_fill, 'n_seeds_lost': len(lost),
    'n_struck_off': struck, 'fill_height_m': fill_height, 'n_jammed': n_jammed,
    'phases': t_phase, 'template': T['name'], 'n_spheres_per_seed': int(len(sph)),
    'contact_law': C.describe(), 'pile_csv': pile_csv, 'fill_npz': fill_npz,
    'fill_source': P['fill_from'] or 'fresh', 'fill_sim_s': t_phase['fill']['sim_s'],
    # per check: t, phase, ke per seed (criterion: fastest rest_trim fraction left out), max speed, cone rise,
    # interactions, O.energy terms (fill only unless track_energy='all'), ke per seed of all seeds, seeds left out
    'energy_trace': trace,
    'n_rattlers_left_out': trace[-1][8],
    'ke_static_per_seed_J': ke_static, 'energy_balance': energy_balance, 'timing': timing,
    'steps_per_s': O.iter / max(1e-9, sum(ph['wall_s'] for ph in t_phase.values())),
})
write_result(P, res)
