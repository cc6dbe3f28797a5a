"""Parameters of every scene: names, defaults, units, accepted ranges (stdlib only).

The one place where scene inputs are defined and checked. Both sides use it: the analysis layer
(``seeddem.runner`` validates before YADE starts) and the scene scripts (``sceneio.read_params``).
Precedence of values: explicitly given > fidelity tier (``fidelity.py``) > scene default.
"""
import difflib
import math

import fidelity


class ParamError(ValueError):
    """One-line message naming the field and the accepted range."""

    def __init__(self, field, message):
        self.field = field
        super().__init__('%s: %s' % (field, message))


class Param:
    def __init__(self, default, lo=None, hi=None, kind=float, choices=None, lo_open=False,
                 hi_open=False, unit='', doc='', hint=''):
        self.default, self.lo, self.hi, self.kind = default, lo, hi, kind
        self.choices, self.lo_open, self.hi_open = choices, lo_open, hi_open
        self.unit, self.doc, self.hint = unit, doc, hint

    def range_text(self):
        if self.choices:
            return 'one of %s' % ', '.join(repr(c) for c in self.choices)
        lo = '-inf' if self.lo is None else repr(self.lo)
        hi = 'inf' if self.hi is None else repr(self.hi)
        kind = 'an integer' if self.kind is int else 'a number'
        unit = (' ' + self.unit) if self.unit else ''
        return '%s in %s%s, %s%s%s' % (kind, '(' if self.lo_open else '[', lo, hi,
                                       ')' if self.hi_open else ']', unit)

    def check(self, name, v):
        if self.choices is not None:
            if v not in self.choices:
                raise ParamError(name, 'must be %s, got %r' % (self.range_text(), v))
            return v
        if self.kind is str:
            if not isinstance(v, str):
                raise ParamError(name, 'must be a string, got %r' % (v,))
            return v
        if self.kind is bool:
            if v not in (True, False, 0, 1):
                raise ParamError(name, 'must be true or false, got %r' % (v,))
            return bool(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or \
                (isinstance(v, float) and not math.isfinite(v)) or \
                (self.kind is int and v != int(v)):
            raise ParamError(name, 'must be %s, got %r' % (self.range_text(), v))
        v = self.kind(v)
        bad = (self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo))) or \
              (self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)))
        if bad:
            raise ParamError(name, 'must be %s, got %r%s' % (self.range_text(), v,
                                                            ('; ' + self.hint) if self.hint else ''))
        return v


class OptParam(Param):
    """A parameter whose default ``None`` means "from the wall-material table" (contact_laws.WALLS)."""

    def check(self, name, v):
        return None if v is None else Param.check(self, name, v)


LAWS = ('hertz_mindlin', 'linear')
WALL_MATERIALS = ('steel', 'aluminium', 'plexiglass', 'plastic', 'brush')

# Parameters that do not change what a run computes: left out of its identity (the run catalogue's key,
# a checkpoint's owner), so a run is reused or resumed across them.
NON_DETERMINING = ('output', 'description', 'vtk_dir', 'max_wall_s')

# Parameters every scene has.
COMMON = {
    'fidelity': Param('smoke', choices=tuple(fidelity.TIERS), doc='fidelity tier (fidelity.py)'),
    'seed': Param(1, 0, 2**31 - 1, kind=int, doc='random seed of the fill / orientations'),
    'output': Param('', kind=str, doc='result JSON path (default results/<scene>/<description>.json)'),
    'description': Param('', kind=str, doc='run name (yade-batch sets it)'),
    'vtk_dir': Param('', kind=str, doc='write VTK files for ParaView here (empty: none)'),
    'max_wall_s': Param(0.0, 0, None, unit='s', doc='stop and fail after this wall time (0: no limit)'),
}

# Contact model (see contact_laws.py for what each value does in YADE).
_MOD_HINT = 'moduli are in Pa (a value in MPa must be multiplied by 1e6)'
CONTACT = {
    'law': Param('hertz_mindlin', choices=LAWS, doc='contact law'),
    'wall_material': Param('steel', choices=WALL_MATERIALS, doc='material of plate and walls'),
    'density_seed': Param(1083.0, 0, 1e4, lo_open=True, unit='kg/m3', doc='seed density (paper 2)'),
    'poisson_seed': Param(0.375, 0, 0.5, hi_open=True, doc='seed Poisson ratio (paper 1 A)'),
    'shear_modulus_seed': Param(3.75e8, 1e5, 1e11, unit='Pa', hint=_MOD_HINT,
                                doc='seed shear modulus (paper 1 B; Table 1 mid-level)'),
    'shear_modulus_wall': OptParam(None, 1e5, 1e12, unit='Pa', hint=_MOD_HINT,
                                   doc='shear modulus of wall_material; unset: wall-material table (steel 70 GPa)'),
    'poisson_wall': OptParam(None, 0, 0.5, hi_open=True,
                             doc='Poisson ratio of wall_material; unset: wall-material table (steel 0.29)'),
    'modulus_scale': Param(1.0, 0, 1, lo_open=True,
                           doc='stiffness softening: every modulus/stiffness is multiplied by this'),
    'e_seed_seed': Param(0.60, 0, 1, lo_open=True, doc='restitution seed-seed (paper 1 C)'),
    'mus_seed_seed': Param(0.30, 0, 2, doc='static friction seed-seed (paper 1 D)'),
    'mur_seed_seed': Param(0.010, 0, 1, doc='rolling friction seed-seed (paper 1 E)'),
    'e_seed_wall': OptParam(None, 0, 1, lo_open=True,
                            doc='restitution seed-wall (paper 1 F); unset: wall-material table (steel 0.50)'),
    'mus_seed_wall': OptParam(None, 0, 2,
                              doc='static friction seed-wall (paper 1 G); unset: wall-material table (steel 0.56)'),
    'mur_seed_wall': OptParam(None, 0, 1,
                              doc='rolling friction seed-wall (paper 1 H); unset: wall-material table (0.020)'),
    # contact_laws.py / docs/CONTACT_LAWS.md
    'restitution_basis': Param('edem', choices=('edem', 'contact', 'clump'),
                               doc='what e means: edem = the EDEM/paper-2 damping formula (as the papers ran); '
                                   'contact = exact for one sphere contact; clump = orientation-mean rebound '
                                   'sqrt(H/h0) of the seed clump (calibrated; clamped where unreachable)'),
    'rolling_model': Param('edem_lever', choices=('edem_standard', 'edem_lever', 'epsd'),
                           doc="rolling friction: edem_lever = EDEM's torque mu_r |Fn| R_c with R_c the lever to the "
                               "centres of mass, as a capped spring (C++; the papers' model at pile scale); "
                               "edem_standard = EDEM's per-body constant torque exactly, twist included (Python "
                               "every step: single bodies, small scenes); epsd = spring capped at mu_r R_eff of the "
                               "member spheres (LIGGGHTS-like; the cross-code check). docs/CONTACT_LAWS.md 7"),
    'mass_basis': Param('union', choices=('mesh', 'union'),
                        doc="clump mass and inertia: union = of the sphere union (EDEM's multi-sphere rule, the "
                            "papers' model), mesh = of the seed mesh"),
    'krot': Param(1e-2, 0, 1e3, unit='N m/rad', doc='rolling spring stiffness before modulus_scale (both laws)'),
    'pair_fix_period': Param(1, 1, 1000, kind=int, doc='steps between the per-contact PyRunner calls'),
    # moisture cohesion (issue 6, contact_laws.py "cohesion"): off at 0, no cost then
    'cohesion_bond': Param(0.0, 0, 10, doc='liquid-bridge attraction per contact as a multiple of the seed weight '
                                            '(Bond number F/(m g)); 0: no cohesion'),
    'cohesion_rupture': Param(2e-4, 0, 0.01, unit='m',
                              doc='bridge rupture distance: after separation the pull falls linearly to 0 here'),
    'cohesion_period': Param(1, 1, 1000, kind=int, doc='steps between the cohesion PyRunner calls (forces held)'),
    'linear_input': Param('stiffness_e', choices=('stiffness_e', 'kn_ks_cn_cs'),
                          doc='linear law: damping from e, or the given cn/cs'),
    'kn_seed_seed': Param(37.5e3, 0, 1e10, lo_open=True, unit='N/m', doc='linear: paper 2 Table 5 (height)'),
    'kn_seed_wall': Param(74.9e3, 0, 1e10, lo_open=True, unit='N/m', doc='linear: paper 2 Table 5 (height)'),
    'ks_seed_seed': Param(30.0e3, 0, 1e10, lo_open=True, unit='N/m', doc='linear: paper 2 Table 5 (height)'),
    'ks_seed_wall': Param(59.9e3, 0, 1e10, lo_open=True, unit='N/m', doc='linear: paper 2 Table 5 (height)'),
    'cn_seed_seed': Param(0.75, 0, 1e4, unit='N s/m', doc='linear, kn_ks_cn_cs: paper 2 Table 6 (height)'),
    'cn_seed_wall': Param(1.06, 0, 1e4, unit='N s/m', doc='linear, kn_ks_cn_cs: paper 2 Table 6 (height)'),
    'cs_seed_seed': Param(0.67, 0, 1e4, unit='N s/m', doc='linear, kn_ks_cn_cs: paper 2 Table 6 (height)'),
    'cs_seed_wall': Param(0.94, 0, 1e4, unit='N s/m', doc='linear, kn_ks_cn_cs: paper 2 Table 6 (height)'),
}

LIFT = {
    'template': Param('geometry/templates/paper1_fit8.json', kind=str, doc='clump template JSON'),
    'n_seeds': Param(1000, 10, 20000, kind=int, doc='seeds put in the cone (paper tier: to the brim)'),
    'size_sd': Param(0.0, 0, 0.3, doc='relative standard deviation of the seed size scale'),
    'lift_speed': Param(0.02, 0, 1, lo_open=True, unit='m/s', doc='cone lift speed (paper 1: 0.02)'),
    'cone_bottom_diameter': Param(0.030, 0.005, 0.5, unit='m', doc='small opening, at the plate'),
    'cone_top_diameter': Param(0.080, 0.005, 0.5, unit='m', doc='big opening'),
    'cone_height': Param(0.120, 0.01, 1, unit='m', doc='cone height'),
    'cone_ring_height': Param(0.010, 0.001, 1, unit='m', doc='the cone is built of rings this tall'),
    'cone_segments': Param(48, 8, 360, kind=int, doc='facets around the cone'),
    'plate_size': Param(0.300, 0.05, 5, unit='m', doc='side of the square steel plate'),
    'dt_factor': Param(2.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
    'rest_speed': Param(1e-3, 0, None, lo_open=True, unit='m/s',
                        doc='static when the rms seed speed (fastest rest_trim fraction left out) is below this'),
    'rest_trim': Param(0.01, 0, 0.1, doc='fraction of the fastest seeds (rattlers) the static criterion leaves out'),
    'explode_speed': Param(5.0, 0, None, lo_open=True, unit='m/s', doc='fail as exploded above'),
    'check_interval': Param(0.01, 0, 1, lo_open=True, unit='s', doc='simulated time between checks'),
    'fill_min_time': Param(0.1, 0, None, unit='s', doc='settling: at least this long'),
    'fill_max_time': Param(1.5, 0, None, lo_open=True, unit='s', doc='settling: fail after'),
    'fill_from': Param('', kind=str, doc="reuse a settled fill: another lift run's <output>_fill.npz (same "
                                         "template); '' = a fresh lattice fill"),
    'refill_min_time': Param(0.03, 0, None, unit='s',
                             doc='reused fill: settling under this run\'s contact parameters at least this long'),
    'max_lift': Param(0.15, 0, 1, lo_open=True, unit='m', doc='jammed if seeds remain after this rise'),
    'rest_min_time': Param(0.1, 0, None, unit='s', doc='after the lift: at least this long'),
    'rest_max_time': Param(2.0, 0, None, lo_open=True, unit='s', doc='after the lift: fail after'),
    'rest_basis': Param('all', choices=('all', 'pile'),
                        doc="the rest criterion over every seed on the plate ('all'), or over the seeds touching "
                            "another seed ('pile': rattlers rolling away do not hold the run)"),
    'checkpoint_every_sim_s': Param(0.0, 0, None, unit='s',
                                    doc='save the run (and reload it) at this simulated-time period; started '
                                        'again, it resumes from the last checkpoint (checkpoint.py); 0: off'),
    'track_energy': Param('fill', choices=('fill', 'all'),
                          doc='O.trackEnergy and the law energies during the fill only (its balance is '
                              'checked; ~9 % of the step cost) or during the whole run'),
}

# The fluted-wheel seed meter of paper 2 (issue 5; fluted_wheel.py, layout in fluted_device.py).
# Paper 2's linear spring-dashpot (Tables 5-6: kn, ks, cn, cs) by default; seed-seed friction is not in
# paper 2, so paper 1's calibrated buckwheat value (0.51) is used.
import fluted_device  # noqa: E402  (stdlib-only sibling)

FLUTED_WHEEL = {
    'template': Param('geometry/templates/paper2_fit8.json', kind=str, doc='clump template JSON (paper-2 seed)'),
    'n_seeds': Param(600, 10, 20000, kind=int,
                     doc='seed load of the box: the factory tops the box up to this count all run long'),
    'wheel_speed_rpm': Param(47.85, 0, 300, lo_open=True, unit='r/min',
                             doc='wheel speed (paper 2: 24.25-55.67; 3.79 g/s at 47.85)'),
    'wheel_diameter': Param(0.060, 0.01, 0.5, unit='m', doc='d_w (paper 2: 60 mm)'),
    'wheel_length': Param(0.020, 0.002, 0.5, unit='m', doc='working length L_w (paper 2: 20 mm)'),
    'groove_radius': Param(0.003, 0, 0.05, lo_open=True, unit='m',
                           doc='r_w (paper 2: 2 / 3 mm); below half the tooth pitch pi d_w/(2 z_w)',
                           hint='a value in mm must be multiplied by 1e-3'),
    'groove_count': Param(20, 1, 200, kind=int, doc='z_w (paper 2: 16 / 20)'),
    'groove_segments': Param(24, 2, 200, kind=int, doc='facets per groove arc'),
    'land_segment_deg': Param(1.5, 0.05, 30, unit='deg', doc='largest facet angle on the lands'),
    'box_height': Param(0.080, 0.01, 1, unit='m', doc='box top above the wheel axis'),
    'seal_gap': Param(0.001, 0, 0.02, unit='m', doc='gap between the wheel and the box wall on the seal side'),
    'brush_angle_deg': Param(40.0, 5, 80, unit='deg', doc='brush position from the top towards the outlet'),
    'brush_gap': Param(0.003, 0, 0.02, unit='m', doc='gap between the brush tip and the lands (not in paper 2: the '
                                                  'meter\'s strongest lever, docs/guides/metering.md)'),
    'brush_tilt_deg': Param(30.0, 0, 60, unit='deg', doc='brush outer end leaning downstream (0: radial)'),
    'brush_stiffness': Param(1.0, 0, 1, lo_open=True,
                             doc='linear law: brush contact stiffness (kn, ks) as a fraction of kn/ks_seed_wall '
                                 '(1: paper 2\'s rigid CAD brush; < 1: bristles that bend)'),
    'brush_yield_force': Param(0.0, 0, 10, unit='N',
                               doc='0 (default): a rigid strip, as paper 2\'s CAD brush; > 0: the bristle model '
                                   '(bristles.py), a seed touching the wheel and pressed on the brush harder than '
                                   'this passes through it'),
    'brush_check_interval': Param(2e-4, 0, 0.01, lo_open=True, unit='s', doc='brush forces checked this often'),
    'brush_length': Param(0.012, 0.001, 0.2, unit='m', doc='radial length of the brush strip'),
    'brush_thickness': Param(0.004, 0.0005, 0.05, unit='m', doc='thickness of the brush strip'),
    'outlet_gap': Param(0.010, 0.001, 0.2, unit='m', doc='outlet casing clearance beside the wheel'),
    'outlet_depth': Param(0.015, 0.001, 0.5, unit='m', doc='casing (seed-tube connector) below the wheel'),
    'tube_clearance': Param(0.010, 0.001, 0.2, unit='m',
                            doc='seed-tube connector wall on the seal side, this far outside the box\'s left wall '
                                '(catches seeds thrown off below the seal)'),
    'monitor_offset': Param(0.010, 0.001, 0.5, unit='m', doc='counting plane below the outlet'),
    'max_facet': Param(0.010, 0.001, 0.5, unit='m', doc='largest facet edge on the walls'),
    'device_dir': Param('', kind=str, doc='load the device from the STL files of seeddem.metering_geometry in '
                                          'this directory (ymport.stl); empty: facets built from the parameters'),
    'wheel_material': Param('aluminium', choices=WALL_MATERIALS, doc='wheel material (contact_laws.WALLS)'),
    'brush_material': Param('brush', choices=WALL_MATERIALS, doc='brush material (paper 2: "seed brush")'),
    'dt_factor': Param(3.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
    'startup_revs': Param(0.5, 0, 100, unit='rev', doc='start-up after the wheel starts, excluded from the rate'),
    'measure_revs': Param(1.0, 0, 1000, lo_open=True, unit='rev', doc='measuring window'),
    'n_subwindows': Param(8, 2, 1000, kind=int, doc='sub-windows of the measuring window for sd and CV'),
    'count_interval': Param(0.002, 0, 0.1, lo_open=True, unit='s', doc='counting plane checked this often'),
    'factory_interval': Param(0.02, 0, 1, lo_open=True, unit='s', doc='box top-up checked this often'),
    'fill_min_time': Param(0.15, 0, 10, unit='s', doc='fill before the wheel starts: at least this long'),
    'fill_max_time': Param(1.0, 0, 20, lo_open=True, unit='s', doc='fill: start the wheel after this at the latest'),
    'fill_rest_speed': Param(0.05, 0, None, lo_open=True, unit='m/s', doc='fill settled below this rms speed'),
    'explode_speed': Param(5.0, 0, None, lo_open=True, unit='m/s', doc='fail as exploded above'),
    'snapshot': Param(True, kind=bool, doc='write the seed positions mid-window (<result>_snapshot.csv)'),
}
_FW_CONTACT = dict(CONTACT, law=Param('linear', choices=LAWS, doc='contact law (paper 2: linear)'),
                   linear_input=Param('kn_ks_cn_cs', choices=('stiffness_e', 'kn_ks_cn_cs'),
                                      doc='linear law: paper 2 Tables 5-6 dashpots (default), or damping from e'),
                   wall_material=Param('plexiglass', choices=WALL_MATERIALS, doc='box, outlet and side walls'),
                   e_seed_seed=Param(0.22, 0, 1, lo_open=True, doc='restitution seed-seed (paper 2 Table 3, pile)'),
                   mus_seed_seed=Param(0.51, 0, 2, doc='static friction seed-seed (paper 1 calibrated D)'),
                   # paper 2 lists no rolling friction: none by default, at the seeds or at any wall of the meter
                   mur_seed_seed=Param(0.0, 0, 1, doc='rolling friction seed-seed (paper 2: none; paper 1 E: 0.010)'),
                   mur_seed_wall=Param(0.0, 0, 1, doc='rolling friction seed-wall, every wall of the meter (paper 2: '
                                                      'none; the wall table: 0.020)'),
                   pair_fix_period=Param(10, 1, 1000, kind=int, doc='steps between the per-contact PyRunner calls'),
                   # paper 2's Table 6, formula (8) inverted with e = 0.22, implies m0 = 19.3-20.0 mg for every
                   # entry, seed-seed and seed-wall alike: the mesh mass (18.4 mg), not the union (29.3 mg for
                   # paper2_paper). docs/guides/metering.md, "Departures from paper 2".
                   mass_basis=Param('mesh', choices=('mesh', 'union'),
                                    doc='clump mass and inertia: mesh (default: the seed mass paper 2\'s Table 6 '
                                        'implies) or union (EDEM\'s multi-sphere rule)'),
                   damping_mass=Param('pair', choices=('pair', 'given'),
                                      doc='kn_ks_cn_cs: given = the cn, cs act on every pair as printed (seed-seed '
                                          'damping ratio 0.64 at the mesh mass); pair = they are paper 2\'s formula '
                                          '(8)-(9) at m0 = table6_mass, re-evaluated at each pair\'s mass '
                                          '(c sqrt(m_pair/m0): the damping ratio 0.43 of e = 0.22 in every pair)'),
                   table6_mass=Param(19.9e-6, 0, 1, lo_open=True, unit='kg',
                                     doc='the normalized mass m0 of paper 2\'s Table 6 (formula (8) inverted at '
                                         'e = 0.22: 19.3-20.0 mg over its 12 entries)'))


def _template_volume_reach(path):
    """(mesh volume m^3, bounding radius m) of a clump template JSON (stdlib)."""
    import json
    import os
    if not os.path.isabs(path) and not os.path.exists(path):
        path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), path)
    try:
        with open(path) as f:
            t = json.load(f)
        reach = max(math.sqrt(x * x + y * y + z * z) + r for x, y, z, r in t['spheres'])
        return float(t['mesh']['volume_m3']), reach
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ParamError('template', 'cannot read the clump template %s (%s)' % (path, e))


def _check_fluted_wheel(P):
    """Cross-field checks of the metering device before YADE starts (fluted_device.py)."""
    try:
        d = fluted_device.check(P)
        vol, reach = _template_volume_reach(P['template'])
        fluted_device.check_load(d, P['n_seeds'], vol, reach)
    except fluted_device.DeviceError as e:
        raise ParamError(e.field, e.message)
    # the rolling moment is set up per contact: a contact waits up to pair_fix_period steps for it
    if (P['mur_seed_seed'] > 0 or P['mur_seed_wall'] > 0) and P['pair_fix_period'] > 10:
        raise ParamError('pair_fix_period', 'must be at most 10 with rolling friction on (mur_seed_seed %g, '
                         'mur_seed_wall %g), got %d (the tiers\' 100 assume paper 2\'s none); set pair_fix_period=10'
                         % (P['mur_seed_seed'], P['mur_seed_wall'], P['pair_fix_period']))
    return P


POST_CHECKS = {'fluted_wheel': _check_fluted_wheel}

SCENES = {
    # the fluted-wheel seed meter of paper 2 (metering rate)
    'fluted_wheel': dict(COMMON, **_FW_CONTACT, **FLUTED_WHEEL),
    # the bottomless conical-cylinder lift of paper 1 (repose angle).
    'cylinder_lift': dict(COMMON, **CONTACT, **LIFT),
    # one clump per template: mass and inertia as YADE holds them (seed model test).
    'clump_props': dict(COMMON, **{
        'templates': Param('geometry/templates/paper1_fit8.json', kind=str,
                           doc='comma-separated template paths'),
        'density_seed': CONTACT['density_seed'],
    }),
    # 50 clumps dropped on a plate: the clump library's smoke scene (issue: seed model).
    'drop_pile': dict(COMMON, **CONTACT, **{
        'template': Param('geometry/templates/paper1_fit8.json', kind=str, doc='clump template JSON'),
        'n_seeds': Param(50, 1, 100000, kind=int, doc='number of seed clumps'),
        'size_sd': Param(0.0, 0, 0.3, doc='relative standard deviation of the seed size scale'),
        'plate_size': Param(0.10, 0.01, 10, unit='m', doc='side of the square plate'),
        'dt_factor': Param(3.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
        'rest_speed': Param(1e-3, 0, None, lo_open=True, unit='m/s', doc='rest when max speed below'),
        'max_time': Param(2.0, 0, None, lo_open=True, unit='s', doc='simulated time limit'),
    }),
    # single-seed tests of the contact laws (contact_laws.py, docs/CONTACT_LAWS.md)
    'single_drop': dict(COMMON, **CONTACT, **{
        'template': Param('geometry/templates/paper1_fit8.json', kind=str, doc='clump template JSON'),
        'body': Param('clump', choices=('clump', 'sphere'), doc='seed clump, or its volume-equivalent sphere'),
        'drop_height': Param(0.5, 0, 5, lo_open=True, unit='m', doc='free-fall height before impact (paper 2)'),
        'start_gap': Param(2e-3, 0, 1, lo_open=True, unit='m',
                           doc='start this far above the plate, moving at the impact speed of drop_height'),
        'n_orientations': Param(8, 1, 10000, kind=int, doc='drops, one orientation each'),
        'orientations': Param('stratified', choices=('stratified', 'random'),
                              doc='stratified: spiral of down-directions over the body; random: uniform'),
        'dt_factor': Param(1.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
        'max_time': Param(1.0, 0, None, lo_open=True, unit='s', doc='simulated time limit per drop'),
    }),
    'single_incline': dict(COMMON, **CONTACT, **{
        'template': Param('geometry/templates/paper1_fit8.json', kind=str, doc='clump template JSON'),
        'body': Param('clump', choices=('clump', 'sphere'), doc='seed clump, or its volume-equivalent sphere'),
        'pose': Param('flat', choices=('flat', 'random'), doc='flat: shortest principal extent vertical'),
        'n_orientations': Param(1, 1, 1000, kind=int, doc='tilts, one start orientation each'),
        'settle_time': Param(0.1, 0, 10, lo_open=True, unit='s', doc='settling on the level plate'),
        'pre_tilt_margin_deg': Param(5.0, 0, 90, doc='fast tilt to atan(mus_wall) minus this, then slow'),
        'fast_tilt_rate_deg_s': Param(60.0, 0, 1e4, lo_open=True, unit='deg/s', doc='rate of the fast tilt'),
        'tilt_rate_deg_s': Param(10.0, 0, 1e3, lo_open=True, unit='deg/s', doc='rate of the slow tilt'),
        'slide_speed': Param(5e-4, 0, 1, lo_open=True, unit='m/s', doc='moving when the seed is faster'),
        'max_angle_deg': Param(80.0, 1, 89, doc='give up above this tilt'),
        'dt_factor': Param(1.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
    }),
    # closed-form rolling-friction checks on single bodies (docs/CONTACT_LAWS.md 7)
    'rolling_checks': dict(COMMON, **CONTACT, **{
        'case': Param('sphere_roll', choices=('sphere_roll', 'axle_roll', 'dumbbell_spin', 'new_contact'),
                      doc='which check (rolling_checks.py)'),
        'radius': Param(1.5e-3, 1e-5, 0.1, unit='m', doc='sphere radius'),
        'half_spacing': Param(2e-3, 0, 0.1, unit='m', doc='axle / dumbbell: member centres at +-this from the '
                                                          'centre of mass (>= radius: disjoint spheres)'),
        'v0': Param(0.05, 0, 10, lo_open=True, unit='m/s', doc='rolling cases: launch speed (spin v0/h)'),
        'w0': Param(20.0, 0, 1e4, lo_open=True, unit='rad/s', doc='dumbbell_spin, new_contact: initial spin'),
        'duration': Param(0.05, 0, 100, lo_open=True, unit='s', doc='simulated time after the launch'),
        'settle_time': Param(0.01, 0, 10, lo_open=True, unit='s', doc='settling on the plate before the launch'),
        'drop_gap': Param(1e-4, 0, 0.1, unit='m', doc='new_contact: gap under the sphere at the start'),
        'dt_factor': Param(1.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
    }),
    'single_roll': dict(COMMON, **CONTACT, **{
        'template': Param('geometry/templates/paper1_fit8.json', kind=str, doc='clump template JSON'),
        'pose': Param('flat', choices=('flat', 'random'), doc='start pose of the seed clump'),
        'v0': Param(0.1, 0, 10, lo_open=True, unit='m/s', doc='initial speed, with the rolling spin v0/h'),
        'duration': Param(0.3, 0, 100, lo_open=True, unit='s', doc='simulated time after the launch'),
        'settle_time': Param(0.02, 0, 10, lo_open=True, unit='s', doc='settling on the plate before the launch'),
        'stop_speed': Param(1e-3, 0, 1, lo_open=True, unit='m/s', doc='stopped below this speed'),
        'dt_factor': Param(1.0, 0, 10, lo_open=True, doc='time step as a multiple of the law time step'),
    }),
}


def _spec(scene):
    if scene not in SCENES:
        raise ParamError('scene', 'must be one of %s, got %r' % (', '.join(sorted(SCENES)), scene))
    return SCENES[scene]


def defaults(scene):
    return {k: p.default for k, p in _spec(scene).items()}


def validate(scene, given):
    """Merge defaults < fidelity tier < given and check every value; return the full dict."""
    spec = _spec(scene)
    for k in given:
        if k not in spec:
            close = difflib.get_close_matches(k, list(spec), n=1)
            raise ParamError(k, 'unknown parameter of scene %r%s' % (
                scene, (" (did you mean '%s'?)" % close[0]) if close else ''))
    tier = given.get('fidelity', spec['fidelity'].default)
    spec['fidelity'].check('fidelity', tier)
    merged = defaults(scene)
    merged.update(fidelity.tier_values(scene, tier))
    merged.update(given)
    out = {k: spec[k].check(k, v) for k, v in merged.items()}
    post = POST_CHECKS.get(scene)
    return post(out) if post else out
