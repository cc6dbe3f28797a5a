"""Rolling-friction checks with a closed form, on single bodies on a facet plate (docs/CONTACT_LAWS.md 7).

case (one per run):
  * sphere_roll   - a sphere of radius r launched rolling at v0: decelerates at 5 mu_r g / 7 (EDEM's torque
                    mu_r |Fn| r on a solid sphere; every model agrees here, the lever is r).
  * axle_roll     - two spheres of radius r clumped on a common axle (centres at +-a along y), launched rolling
                    along x on both: the contact points lie sqrt(a^2 + r^2) from the centre of mass, so EDEM's
                    deceleration is 5 mu_r g sqrt(a^2 + r^2) / (7 r) (I about the axle = 2/5 m r^2); a model
                    with the member radius as lever gives 5 mu_r g / 7.
  * dumbbell_spin - the same two spheres lying along x, spinning about the vertical at w0, frictionless
                    (mus_seed_wall 0): only twist resists, EDEM's angular deceleration is
                    mu_r m g sqrt(a^2 + r^2) / I_zz with I_zz = m (2/5 r^2 + a^2); a model without twist
                    resistance gives 0.
  * new_contact   - a sphere spinning at w0 about y dropped from drop_gap onto the plate: every step the rolling
                    moment of each contact against its pair's cap mu_r r |Fn|, before and after the per-contact
                    set-up (pair_fix_period), and the moment a mu_r = 0 contact keeps.
The body's mass and inertia are YADE's own of the sphere union (disjoint spheres: exact sums).
Run: yade -n -x rolling_checks.py params.json
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
from sceneio import read_params, write_result, fail  # noqa: E402
P = read_params('rolling_checks')

import numpy as np  # noqa: E402
from yade import O, Vector3, utils  # noqa: E402
import contact_laws  # noqa: E402
import seedclumps  # noqa: E402

G = 9.81
CASE, r, a = P['case'], P['radius'], P['half_spacing']
C = contact_laws.build(P, template='sphere')
L = 0.2
O.bodies.append([utils.facet([Vector3(-L, -L, 0), Vector3(L, -L, 0), Vector3(L, L, 0)], material=C.wall_mat),
                 utils.facet([Vector3(-L, -L, 0), Vector3(L, L, 0), Vector3(-L, L, 0)], material=C.wall_mat)])
z0 = r + (P['drop_gap'] if CASE == 'new_contact' else 1e-7)
if CASE in ('sphere_roll', 'new_contact'):
    bid = O.bodies.append(utils.sphere(Vector3(0, 0, z0), r, material=C.seed_mat))
else:
    axis = Vector3(0, 1, 0) if CASE == 'axle_roll' else Vector3(1, 0, 0)
    bid, _ = O.bodies.appendClumped([utils.sphere(Vector3(0, 0, z0) + axis * s, r, material=C.seed_mat)
                                     for s in (-a, a)], discretization=0)
C.prepare_clump(bid)
O.engines = C.engines(gravity=(0, 0, -G))
O.dt = C.time_step(P['dt_factor'])
b = O.bodies[bid]
m, I = b.state.mass, b.state.inertia
mur = C.walls[C.wall_mat].mur
lever = math.sqrt(a * a + r * r)


def steps(n):
    for _ in range(n):
        O.step()


def fit_rate(t, y):
    """Slope of y(t) by least squares (the deceleration when y decreases)."""
    return float(-np.polyfit(t, y, 1)[0]) if len(t) >= 5 else None


out = {'case': CASE, 'radius_m': r, 'half_spacing_m': a, 'mass_kg': m, 'inertia_kg_m2': [I[0], I[1], I[2]],
       'mur_seed_wall': mur, 'dt_s': O.dt}
if CASE != 'new_contact':
    steps(max(1, int(P['settle_time'] / O.dt)))          # settle onto the plate
    t0 = O.time
    if CASE == 'dumbbell_spin':
        w = Vector3(0, 0, P['w0'])
    else:
        b.state.vel = Vector3(P['v0'], 0, 0)
        w = Vector3(0, P['v0'] / b.state.pos[2], 0)
    if b.isClump:
        seedclumps.set_angular_velocity(b, w)
    else:
        b.state.angVel = w
    chunk = max(1, int(P['duration'] / 400 / O.dt))
    trace = []
    while O.time - t0 < P['duration']:
        steps(chunk)
        s = b.state
        trace.append((O.time - t0, s.vel[0], s.angVel[2], s.vel.norm(), abs(s.angVel[2])))
        if not math.isfinite(s.vel.norm()):
            fail(P, 'nan: the body velocity is not finite at t=%.4g s' % O.time)
    t, vx, wz, sp, wabs = np.array(trace).T
    if CASE == 'dumbbell_spin':
        live = wabs > 0.05 * P['w0']
        out.update(angular_deceleration_fit_rad_s2=fit_rate(t[live], wz[live]),
                   angular_deceleration_edem_rad_s2=mur * m * G * lever / I[2] if b.isClump else None,
                   angular_deceleration_edem_hand_rad_s2=mur * G * lever / (0.4 * r * r + a * a),
                   spin_end_rad_s=float(wz[-1]), w0_rad_s=P['w0'], lever_m=lever, inertia_zz_kg_m2=I[2])
    else:
        live = sp > 0.05 * P['v0']
        k = 5.0 * mur * G / 7.0
        out.update(deceleration_fit_m_s2=fit_rate(t[live], vx[live]), speed_end_m_s=float(sp[-1]),
                   deceleration_edem_m_s2=k * (lever / r if CASE == 'axle_roll' else 1.0),
                   deceleration_member_radius_m_s2=k, lever_m=lever if CASE == 'axle_roll' else r, v0_m_s=P['v0'])
else:
    b.state.angVel = Vector3(0, P['w0'], 0)
    ratio_before, ratio_after, left_mur0, n_contact_steps, set_up_at = 0.0, 0.0, 0.0, 0, None
    for k in range(int(P['duration'] / O.dt)):
        O.step()
        for i in O.interactions.all(True):
            p = i.phys
            fn = p.normalForce.norm()
            mb = p.momentBend.norm()
            n_contact_steps += 1
            done = p.ktw == contact_laws._FLAG
            if done and set_up_at is None:
                set_up_at = n_contact_steps
            if mur > 0 and fn > 0:
                q = mb / (mur * r * fn)
                if done:
                    ratio_after = max(ratio_after, q)
                else:
                    ratio_before = max(ratio_before, q)
            if mur == 0 and done:
                left_mur0 = max(left_mur0, mb)
    out.update(max_moment_over_cap_before_setup=ratio_before, max_moment_over_cap_after_setup=ratio_after,
               moment_left_with_mur0_N_m=left_mur0, contact_steps=n_contact_steps, set_up_at_contact_step=set_up_at,
               w0_rad_s=P['w0'], drop_gap_m=P['drop_gap'])
out['contact_law'] = C.describe()
write_result(P, out)
