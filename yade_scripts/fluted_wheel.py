"""External fluted-wheel seed metering device (paper 2): the metering rate in g/s.

The device (fluted_device.py: wheel d_w x L_w with z_w semicircular grooves of radius r_w, seed box,
brush strip, outlet casing, side walls) is built as facets from the parameters, or loaded from the STL
files of ``seeddem.geometry.fluted_wheel`` (``device_dir``). A seed factory fills the box with paper-2 seed
clumps and keeps it topped up to ``n_seeds`` all run long (the wheel stays flooded); the wheel is started
when the fill has settled and turns at ``wheel_speed_rpm`` (RotationEngine). Seeds whose centre passes the
monitoring plane below the outlet are counted (time, mass) and erased. The metering rate is the mass
counted in a steady window (``measure_revs`` revolutions after ``startup_revs`` of start-up) per unit
time; its sd and CV over ``n_subwindows`` sub-windows and over single groove periods (the pulsation),
seeds per groove, seeds left in the box and an integer mass balance (put in = still in the device +
counted + lost) are reported. Seeds leaving the domain any other way are erased and counted as lost.
Run: yade -n -x fluted_wheel.py params.json
"""
import sys, os, math, time, json
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail, progress
P = read_params('fluted_wheel')

import numpy as np
from yade import O, Vector3, utils, RotationEngine, PyRunner, Sphere
import contact_laws, seedclumps, fluted_device as FD
from bristles import Bristles, segment_distance

T_CPU0 = time.process_time()
T_WALL0 = time.time()       # the share of wall time outside YADE's C++ engines is measured from here
rng = np.random.default_rng(P['seed'])
try:
    T = seedclumps.load_template(P['template'])
except seedclumps.TemplateError as e:
    fail(P, str(e))


def table6_damping(P, m_seed):
    """Paper 2's Table 6 dashpots for the pairs of this run (damping_mass). Table 6 is formula (8)-(9) at one
    normalized mass m0 (table6_mass) for seed-seed and seed-wall alike; 'pair' re-evaluates it at each pair's
    own mass (m/2 seed-seed, m seed-wall), c sqrt(m_pair/m0), which keeps its damping ratio (e = 0.22);
    'given' applies the printed c to every pair."""
    if P['law'] != 'linear' or P['linear_input'] != 'kn_ks_cn_cs' or P['damping_mass'] == 'given':
        return dict(P), {'damping_mass': P['damping_mass'], 'factor_seed_seed': 1.0, 'factor_seed_wall': 1.0}
    f_ss = math.sqrt(m_seed / 2 / P['table6_mass'])
    f_sw = math.sqrt(m_seed / P['table6_mass'])
    PC = dict(P)
    for k, f in (('cn_seed_seed', f_ss), ('cs_seed_seed', f_ss), ('cn_seed_wall', f_sw), ('cs_seed_wall', f_sw)):
        PC[k] = P[k] * f
    return PC, {'damping_mass': 'pair', 'table6_mass_kg': P['table6_mass'], 'seed_mass_kg': m_seed,
                'factor_seed_seed': f_ss, 'factor_seed_wall': f_sw}


PC, damping_note = table6_damping(P, seedclumps.seed_mass(T, density=P['density_seed'], basis=P['mass_basis']))
C = contact_laws.build(PC)
mats = {P['wall_material']: C.wall_mat}
for name in (P['wheel_material'], P['brush_material']):
    if name not in mats:     # the meter's rolling friction is one value for every wall (mur_seed_wall)
        mats[name] = C.add_wall_material(name, mur=P['mur_seed_wall'])
brush_note = 'brush contacts as the %s wall' % P['brush_material']
if P['law'] == 'linear' and P['brush_stiffness'] != 1.0:
    if P['brush_material'] in (P['wall_material'], P['wheel_material']):
        brush_note = 'brush_stiffness ignored: the brush shares its material with other walls'
    else:
        bp = C.walls[mats[P['brush_material']]]
        bp.kn *= P['brush_stiffness']
        bp.ks *= P['brush_stiffness']
        if getattr(bp, 'zeta', None) is None:          # given dashpots: keep the damping ratio
            bp.cn_given *= math.sqrt(P['brush_stiffness'])
            bp.cs_given *= math.sqrt(P['brush_stiffness'])
        brush_note = 'compliant brush: kn, ks = %g x the seed-wall values (%.4g, %.4g N/m)' % (
            P['brush_stiffness'], bp.kn, bp.ks)
        C._linear_material_defaults()     # a new brush contact has the softened values from its first step

D = FD.check(P)
L = FD.layout(D)
R, YH = L['R'], L['y_half']
BOX = np.array(FD.box_polygon(D))
PART_MAT = {'wheel': P['wheel_material'], 'brush': P['brush_material'], 'box': P['wall_material'],
            'outlet': P['wall_material'], 'side_walls': P['wall_material']}
COLORS = {'wheel': (0.8, 0.6, 0.2), 'brush': (0.2, 0.2, 0.8), 'box': (0.6, 0.6, 0.6),
          'outlet': (0.5, 0.5, 0.5), 'side_walls': (0.9, 0.9, 0.9)}


def _is_cap(tri):
    a, b, c = (np.asarray(v, float) for v in tri)
    n = np.cross(b - a, c - a)
    return abs(n[1]) > 0.99 * np.linalg.norm(n)


part_ids = {}
if P['device_dir']:
    # the STL files written by seeddem.geometry.fluted_wheel (mm); they must be the device of these parameters
    from yade import ymport
    ddir = seedclumps.resolve(P['device_dir'])
    try:
        with open(os.path.join(ddir, 'device.json')) as f:
            dj = json.load(f)
    except (OSError, ValueError) as e:
        fail(P, 'device_dir: cannot read %s/device.json (%s)' % (ddir, e))
    diff = [k for k in FD.KEYS if abs(float(dj['params'][k]) - float(D[k])) > 1e-9 * max(1.0, abs(float(D[k])))]
    if diff:
        fail(P, 'device_dir: %s was built for other parameters (%s); rebuild it with python -m '
             'seeddem.geometry.fluted_wheel' % (ddir, ', '.join('%s %g != %g' % (k, dj['params'][k], D[k]) for k in diff)))
    for part in FD.STL_PARTS:
        bodies = ymport.stl(os.path.join(ddir, '%s_mm.stl' % part), scale=1e-3, material=mats[PART_MAT[part]],
                            color=COLORS[part])
        keep = []
        for b in bodies:
            vs = [b.state.pos + b.state.ori * v for v in b.shape.vertices]
            if part in ('wheel', 'brush') and _is_cap([(v[0], v[1], v[2]) for v in vs]):
                continue                  # end caps lie on the side walls
            keep.append(b)
        part_ids[part] = O.bodies.append(keep)
else:
    tris = FD.triangles(D)
    for part, pieces in FD.STL_PARTS.items():
        fac = [utils.facet([Vector3(*v) for v in tri], material=mats[PART_MAT[part]], color=COLORS[part])
               for piece in pieces if not piece.endswith('_caps') for tri in tris[piece]]
        part_ids[part] = O.bodies.append(fac)
wheel_ids = list(part_ids['wheel'])

# --- the brush's bristles part under a wedged seed (bristles.py; brush_yield_force 0: a rigid strip)
bristles = Bristles(P['law'], part_ids['brush'], wheel_ids, L['brush'], P['brush_yield_force'])
window = [math.inf, math.inf]     # (t0, t1) of the measuring window once the wheel turns

# --- seed factory: free lattice sites in the box above the wheel top, at least one seed reach from
# every box boundary; a site is free when no seed centre is within one lattice pitch.
sph = T['_spheres']
reach = float(np.max(np.linalg.norm(sph[:, :3], axis=1) + sph[:, 3]))
pitch = 2 * reach * 1.05


def in_box(xz):
    """Vectorised point-in-polygon of (n, 2) points in the box polygon."""
    x, z = xz[:, 0], xz[:, 1]
    inside = np.zeros(len(xz), bool)
    P0, P1 = BOX, np.roll(BOX, -1, axis=0)
    for (x1, z1), (x2, z2) in zip(P0, P1):
        cross = (z1 > z) != (z2 > z)
        with np.errstate(divide='ignore', invalid='ignore'):
            xc = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
        inside ^= cross & (x < xc)
    return inside


gx = np.arange(L['left_x'] + reach * 1.05, L['box_right_x'] - reach * 1.05 + 1e-12, pitch)
gy = np.arange(-YH + reach * 1.02, YH - reach * 1.02 + 1e-12, pitch)
if len(gy) == 0:
    gy = np.array([0.0])
gz = np.arange(R + reach * 1.05, L['box_top_z'] - reach + 1e-12, pitch)
sites = np.array([(x, y, z) for z in gz for x in gx for y in gy])
if len(sites):
    xz = sites[:, [0, 2]]
    dmin = np.min([segment_distance(xz, BOX[i], BOX[(i + 1) % len(BOX)]) for i in range(len(BOX))], axis=0)
    sites = sites[in_box(xz) & (dmin > reach * 1.02)]
if len(sites) == 0:
    fail(P, 'geometry: no room for a seed factory site in the box (box_height %.4g m, reach %.4g m)'
         % (L['box_top_z'], reach))

live = set()          # clump ids in the domain
n_inserted = [0]
n_refills = [0]
events = []           # counted seeds: [t, mass, x]
lost = []             # [t, reason, x, y, z, x, y, z at the check before, through the bristles?]
last_seen = {}        # clump id -> (x, y, z) at the previous check
n_counted_after_pass = [0]
flags = {}
m_seed = [None]


def live_positions():
    ids = list(live)
    pos = np.array([[O.bodies[c].state.pos[k] for k in range(3)] for c in ids]) if ids else np.zeros((0, 3))
    return ids, pos


def n_in_box(pos=None):
    if pos is None:
        pos = live_positions()[1]
    return int(np.count_nonzero(in_box(pos[:, [0, 2]]))) if len(pos) else 0


def factory(force=False):
    """Top the box up to n_seeds: new seeds at free sites (random orientation, small jitter)."""
    ids, pos = live_positions()
    need = P['n_seeds'] - (n_in_box(pos) if len(pos) else 0)
    if need <= 0:
        return 0
    if len(pos):
        d2 = ((sites[:, None, :] - pos[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        free = np.nonzero(d2 > pitch * pitch)[0]
    else:
        free = np.arange(len(sites))
    if len(free) == 0:
        return 0
    free = free[np.argsort(-sites[free, 2] + 1e-6 * rng.random(len(free)))]   # from the top down
    free = free[:need]
    for i in free:
        p = sites[i] + rng.uniform(-0.02, 0.02, 3) * pitch
        cid = seedclumps.add_seed(T, Vector3(*p), seedclumps.random_orientation(rng), C.seed_mat,
                                  density=P['density_seed'],
                              mass_basis=P['mass_basis'])
        C.prepare_clump(cid)
        bristles.mark_seed(cid)
        O.bodies[cid].state.vel = Vector3(0, 0, -0.3)
        live.add(cid)
        if m_seed[0] is None:
            m_seed[0] = O.bodies[cid].state.mass
    n_inserted[0] += len(free)
    n_refills[0] += 1
    return len(free)


# the domain, 3 mm outside the walls: the box's left wall above the axis, the tube's below it; below the
# outlet the seeds fall freely to the counting plane
X_BOX_LO, X_TUBE_LO, X_HI = L['left_x'] - 0.003, L['tube_left_x'] - 0.003, L['x_max'] + 0.003
Z_TOP = L['box_top_z'] + 0.05
ZMON = L['monitor_z']


def count():
    """Counting plane and domain check: erase counted and lost seeds; flag NaN or explosion."""
    out = []
    vmax = 0.0
    t = O.time
    for c in live:
        s = O.bodies[c].state
        p = s.pos
        x, y, z = p[0], p[1], p[2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            flags['nan'] = 'non-finite position of seed %d at t=%.4f s' % (c, t)
            continue
        v = s.vel.norm()
        if v > vmax:
            vmax, where = v, (x, y, z)
        if z < ZMON:
            events.append([t, s.mass, x])
            out.append(c)
            n_counted_after_pass[0] += c in bristles.passed
        elif z > Z_TOP or (z > L['outlet_z'] and (x < (X_BOX_LO if z > 0 else X_TUBE_LO) or x > X_HI
                                                   or abs(y) > YH + 1e-3)):
            lost.append([t, 'left the domain', x, y, z] + list(last_seen.get(c, (None,) * 3)) + [c in bristles.passed])
            out.append(c)
        else:
            last_seen[c] = (x, y, z)
    for c in out:
        live.discard(c)
        last_seen.pop(c, None)
        O.bodies.erase(c, True)
    flags['vmax'] = vmax
    if vmax > P['explode_speed']:
        flags['explosion'] = 'a seed reached %.2f m/s at t=%.4f s at (%.1f, %.1f, %.1f) mm (a wedged seed, or a time step too large)' % (
            vmax, t, 1e3 * where[0], 1e3 * where[1], 1e3 * where[2])


factory()
O.dt = C.time_step(P['dt_factor'])
omega = P['wheel_speed_rpm'] * 2 * math.pi / 60.0
rot = RotationEngine(ids=wheel_ids, rotationAxis=(0, 1, 0), angularVelocity=omega, rotateAroundZero=True,
                     zeroPoint=(0, 0, 0), label='wheelRot', dead=True)
count_every = max(1, int(round(P['count_interval'] / O.dt)))
factory_every = max(1, int(round(P['factory_interval'] / O.dt)))
brush_every = max(1, int(round(P['brush_check_interval'] / O.dt)))
O.engines = C.engines(kinematic=[rot], extra=[
    PyRunner(command='count()', iterPeriod=count_every, label='counter'),
    PyRunner(command='factory()', iterPeriod=factory_every, label='factoryRunner'),
    PyRunner(command='bristles.check(O.time, live, window[0] <= O.time < window[1])', iterPeriod=brush_every,
             label='brushRunner')]
    # the bristles' per-step hold only when they can part (a rigid strip has none to hold)
    + ([PyRunner(command='bristles.hold()', iterPeriod=1, label='bristleRunner')] if bristles.fy > 0 else []),
    gravity=(0, 0, -9.81))
O.timingEnabled = True      # per-engine exec times (the benchmark's outside-engine share)
if P['vtk_dir']:
    from yade import VTKRecorder
    os.makedirs(P['vtk_dir'], exist_ok=True)
    O.engines = O.engines + [VTKRecorder(fileName=os.path.join(P['vtk_dir'], 'meter-'),
                                         recorders=['spheres', 'facets', 'velocity', 'clumpId'],
                                         iterPeriod=max(1, int(0.02 / O.dt)))]
print('fluted_wheel: %d facets (%s), %d factory sites, seed %s (%d spheres, %.3g mg), dt = %.3g s, law %s, '
      'r_w %.3g mm, z_w %d, %.2f r/min' % (sum(len(v) for v in part_ids.values()),
                                          ', '.join('%s %d' % (k, len(v)) for k, v in part_ids.items()),
                                          len(sites), T['name'], len(sph), 1e6 * m_seed[0], O.dt, P['law'],
                                          1e3 * D['groove_radius'], D['groove_count'], P['wheel_speed_rpm']))
t_wall0 = time.time()
chunk_t = 0.05


def check_flags(phase):
    for k in ('nan', 'explosion'):
        if k in flags:
            fail(P, '%s: %s (%s)' % (k, flags[k], phase), n_inserted=n_inserted[0], n_counted=len(events))
    if P['max_wall_s'] and time.time() - t_wall0 > P['max_wall_s']:
        fail(P, 'timeout: wall time above max_wall_s=%g s in %s at t=%.3f s' % (P['max_wall_s'], phase, O.time))


def rms_speed():
    v = [O.bodies[c].state.vel.norm() for c in live]
    return float(np.sqrt(np.mean(np.square(v)))) if v else 0.0


# the bed over the wheel: its top is the height below which 95 % of the centres of the box's slow seeds lie
# (slower than BED_SPEED: not the factory's seeds still falling onto it); a seed layer is the geometric mean of
# the seed mesh's bounding box (paper 2's Table 1 equivalent diameter, 4.67 mm)
SEED_LAYER = float(np.prod(T['mesh']['bbox_m']) ** (1.0 / 3.0))
BED_SPEED = 0.2


def box_state():
    """(seeds in the box, height of the bed's top above the wheel's crown in m)."""
    ids = list(live)
    if not ids:
        return 0, -R
    st = [O.bodies[c].state for c in ids]
    pos = np.array([[s.pos[0], s.pos[1], s.pos[2]] for s in st])
    speed = np.array([s.vel.norm() for s in st])
    inside = in_box(pos[:, [0, 2]])
    z = pos[inside & (speed < BED_SPEED), 2]
    return int(np.count_nonzero(inside)), (float(np.quantile(z, 0.95)) - R if len(z) else -R)


trace = []            # t, phase, seeds in box, seeds live, counted, rms speed, bed top above the crown (m)
phases = {}

# --- 1. fill (wheel at rest)
tw, ts = time.time(), O.iter
fill_end = 'time_limit'
while O.time < P['fill_max_time']:
    O.run(max(1, int(round(chunk_t / O.dt))), True)
    check_flags('fill')
    (nb, bed), v = box_state(), rms_speed()
    trace.append([O.time, 'fill', nb, len(live), len(events), v, bed])
    progress('fill t=%.3f s box %d/%d live %d rms %.3f m/s bed %.1f mm over the crown'
             % (O.time, nb, P['n_seeds'], len(live), v, 1e3 * bed))
    if O.time >= P['fill_min_time'] and nb >= 0.98 * P['n_seeds'] and v < P['fill_rest_speed']:
        fill_end = 'criterion'
        break
phases['fill'] = {'sim_s': O.time, 'wall_s': time.time() - tw, 'steps': O.iter - ts, 'end': fill_end}
n_counted_fill = len(events)

# --- 2. start-up and 3. measuring window (wheel turning)
t_start = O.time
period = 60.0 / P['wheel_speed_rpm']
t0 = t_start + P['startup_revs'] * period
t1 = t0 + P['measure_revs'] * period
window[:] = [t0, t1]
rot.dead = False
snapshot_path = os.path.splitext(P['output'])[0] + '_snapshot.csv'
snap_done = not P['snapshot']
box_min = [None]
bed_window = []
tw, ts = time.time(), O.iter
while O.time < t1 - 1e-12:
    n = int(round(min(chunk_t, t1 - O.time) / O.dt))
    O.run(max(1, n), True)
    check_flags('run')
    phase = 'startup' if O.time < t0 else 'window'
    (nb, bed), v = box_state(), rms_speed()
    trace.append([O.time, phase, nb, len(live), len(events), v, bed])
    if phase == 'window':
        box_min[0] = nb if box_min[0] is None else min(box_min[0], nb)
        bed_window.append(bed)
    progress('%s t=%.3f s (window %.3f-%.3f) box %d live %d counted %d bed %.1f mm vmax %.2f m/s'
             % (phase, O.time, t0, t1, nb, len(live), len(events), 1e3 * bed, flags.get('vmax', 0.0)))
    if not snap_done and O.time >= 0.5 * (t0 + t1):
        S = np.array([[b.state.pos[0], b.state.pos[1], b.state.pos[2], b.shape.radius, b.clumpId]
                      for b in O.bodies if b is not None and isinstance(b.shape, Sphere) and b.isClumpMember])
        os.makedirs(os.path.dirname(os.path.abspath(snapshot_path)), exist_ok=True)
        tmp = snapshot_path + '.tmp'
        np.savetxt(tmp, S.reshape(-1, 5), delimiter=',', header='x,y,z,r,clump', comments='',
                   fmt=['%.7e'] * 4 + ['%d'])
        os.replace(tmp, snapshot_path)
        snap_angle = omega * (O.time - t_start)
        snap_done = True
count()                                   # the last seeds across the plane
phases['run'] = {'sim_s': O.time - t_start, 'wall_s': time.time() - tw, 'steps': O.iter - ts}

# --- measurement
ev = np.array(events, float).reshape(-1, 3)
tt, mm = ev[:, 0], ev[:, 1]
win = (tt >= t0) & (tt < t1)
window_s = t1 - t0
mass_w = float(mm[win].sum())
rate = 1e3 * mass_w / window_s


def sub_rates(n_sub, length):
    edges = t0 + length * np.arange(n_sub + 1)
    return np.array([1e3 * mm[(tt >= a) & (tt < b)].sum() / length for a, b in zip(edges, edges[1:])])


subs = sub_rates(P['n_subwindows'], window_s / P['n_subwindows'])
groove_period = period / D['groove_count']
n_gp = int(math.floor(window_s / groove_period + 1e-9))
gsubs = sub_rates(n_gp, groove_period) if n_gp >= 2 else np.array([])
halves = sub_rates(2, window_s / 2)
n_window = int(np.count_nonzero(win))
grooves_passed = P['measure_revs'] * D['groove_count']
after_start = tt[tt >= t_start]
n_in_device = sum(1 for b in O.bodies if b is not None and b.isClump)
n_in_box_end = n_in_box()
mass_in = n_inserted[0] * m_seed[0]
v_groove = FD.groove_volume_per_rev(D)
m_per_rev = mass_w / P['measure_revs']
wall_run = phases['fill']['wall_s'] + phases['run']['wall_s']
steps_run = phases['fill']['steps'] + phases['run']['steps']
res = {
    'metering_rate_g_s': rate,
    'rate_sd_g_s': float(np.std(subs, ddof=1)),
    'rate_cv': float(np.std(subs, ddof=1) / np.mean(subs)) if np.mean(subs) > 0 else None,
    'subwindow_rates_g_s': subs.tolist(), 'subwindow_s': window_s / P['n_subwindows'],
    'groove_period_s': groove_period,
    'groove_period_rates_g_s': gsubs.tolist(),
    'groove_period_cv': float(np.std(gsubs, ddof=1) / np.mean(gsubs)) if len(gsubs) >= 2 and np.mean(gsubs) > 0 else None,
    'rate_first_half_g_s': float(halves[0]), 'rate_second_half_g_s': float(halves[1]),
    'seeds_per_groove': n_window / grooves_passed,
    'seeds_per_s': n_window / window_s,
    'mass_per_rev_g': 1e3 * m_per_rev,
    'groove_volume_per_rev_m3': v_groove,
    'groove_volume_per_rev_exact_m3': FD.groove_volume_per_rev(D, exact=True),
    'groove_fill_fraction': m_per_rev / (P['density_seed'] * v_groove),
    'wheel_start_s': t_start, 'startup_s': t0 - t_start, 'window_start_s': t0, 'window_end_s': t1,
    'window_s': window_s, 'first_seed_after_start_s': float(after_start.min() - t_start) if len(after_start) else None,
    'n_in': int(n_inserted[0]), 'n_in_device': int(n_in_device), 'n_counted': int(len(events)),
    'n_lost': int(len(lost)), 'n_counted_window': n_window, 'n_counted_during_fill': int(n_counted_fill),
    'n_in_box_end': int(n_in_box_end), 'n_in_box_min_window': box_min[0], 'n_box_load': P['n_seeds'],
    'n_factory_batches': int(n_refills[0]),
    # the wheel flooded: the bed's top over the crown in the window (min, median) and in seed layers
    'bed_top_above_crown_min_m': min(bed_window) if bed_window else None,
    'bed_top_above_crown_median_m': float(np.median(bed_window)) if bed_window else None,
    'seed_layer_m': SEED_LAYER,
    'bed_layers_min': min(bed_window) / SEED_LAYER if bed_window else None,
    'damping': damping_note,
    'mass_balance_closes': int(n_inserted[0]) == int(n_in_device) + len(events) + len(lost),
    'mass_in_g': 1e3 * mass_in, 'mass_counted_g': 1e3 * float(mm.sum()),
    'mass_in_device_g': 1e3 * n_in_device * m_seed[0], 'mass_lost_g': 1e3 * len(lost) * m_seed[0],
    'seed_mass_kg': m_seed[0],
    'counted_x_outlet_side': int(np.count_nonzero(ev[:, 2] > 0)),
    'lost': lost[:50],
    'count_times_s': [round(float(t), 5) for t in tt],
    'trace': trace, 'phases': phases,
    'template': T['name'], 'n_spheres_per_seed': int(len(sph)),
    'device': {k: D[k] for k in FD.KEYS}, 'device_source': P['device_dir'] or 'parameters (fluted_device.py)',
    'facets': {k: len(v) for k, v in part_ids.items()},
    'wheel_angle_end_rad': omega * (O.time - t_start),
    'factory_sites': int(len(sites)),
    'steps_per_s': steps_run / max(1e-9, wall_run),
    'cpu_time_s': time.process_time(),
    'contact_law': C.describe(), 'brush_model': brush_note,
    'n_counted_after_brush_pass': int(n_counted_after_pass[0]),
}
res.update(bristles.summary(t0, t1))
# the same definition as cylinder_lift.py: everything that is not YADE's C++ engines (set-up, our
# PyRunners: counter, factory, bristles, per-contact law; the checks between O.run chunks; measurement)
engine_s, python_engine_s = {}, 0.0
for eng in O.engines:
    name = eng.label or type(eng).__name__
    engine_s[name] = engine_s.get(name, 0.0) + eng.execTime * 1e-9
    if isinstance(eng, PyRunner):
        python_engine_s += eng.execTime * 1e-9
total_s = time.time() - T_WALL0
cxx_s = sum(engine_s.values()) - python_engine_s
res['timing'] = {'engines_s': engine_s, 'python_in_engines_s': python_engine_s, 'cxx_engines_s': cxx_s,
                 'total_s': total_s, 'outside_engine_share': max(0.0, total_s - cxx_s) / max(1e-9, total_s),
                 'python_share': None}
if P['snapshot'] and snap_done and os.path.exists(snapshot_path):
    res['snapshot_csv'] = snapshot_path
    res['snapshot_wheel_angle_rad'] = snap_angle
write_result(P, res)
