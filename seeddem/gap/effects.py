"""Experiments, baseline models and the effect library of the gap diagnosis (issue 6).

Everything that maps a diagnosis-level quantity to YADE scene parameters lives here:

* ``EXPERIMENTS`` -- the experiments the diagnosis understands: which scene runs them, which condition keys
  a data point may set (with their accepted values), which observables it reports (with their physical
  range, used by data validation) and how each observable is read from the scene's result JSON.
* ``MODELS`` -- baseline models: the free baseline parameters theta (each one sets one or more scene
  parameters, optionally only under a condition such as ``wall_material = plexiglass``) and the fixed
  scene settings of the model (fidelity tier, orientations per test, templates).
* ``EFFECTS`` -- the candidate unmodelled effects: a named switch of the scenes with one continuous
  parameter, its range, the probe levels at which the model side simulates it, and what it sets.

A baseline model has every effect switched off: no rolling resistance (mu_r = 0), the seed-shaped clump
of the tier, one seed size, no cohesion, seed-wall friction equal to seed-seed friction (model ``tied``).
"""
from dataclasses import dataclass, field

from seeddem.errors import InputError

WALL_MATERIALS = ('steel', 'aluminium', 'plexiglass', 'plastic', 'brush')


def _se_move_angle(res):
    vals = [r['angle_deg'] for r in res.get('runs', []) if r.get('angle_deg') is not None]
    if len(vals) < 2:
        return None
    m = sum(vals) / len(vals)
    return (sum((v - m) ** 2 for v in vals) / (len(vals) - 1) / len(vals)) ** 0.5


def _mean_move_angle(res):
    vals = [r['angle_deg'] for r in res.get('runs', []) if r.get('angle_deg') is not None]
    if not vals:
        raise ValueError('no start orientation moved before max_angle_deg')
    return sum(vals) / len(vals)


#: experiment -> scene, condition keys (name -> tuple of choices, or (lo, hi) numeric range), observables
#: (name -> (lo, hi) physical range, unit, reader of the result JSON)
EXPERIMENTS = {
    'incline': dict(
        scene='single_incline.py',
        doc="paper 2's inclinometer: a seed on a plate tilted until it moves; the tilt angle (deg)",
        conditions={'wall_material': WALL_MATERIALS, 'pose': ('flat', 'random')},
        defaults={'wall_material': 'steel', 'pose': 'flat'},
        observables={
            'sliding_angle_deg': dict(range=(0.0, 90.0), unit='deg', read=_mean_move_angle, se=_se_move_angle,
                                      each=lambda r: [x['angle_deg'] for x in r.get('runs', [])
                                                      if x.get('angle_deg') is not None],
                                      doc='tilt at which the seed moves (mean over start orientations); '
                                          'paper 2: mu_s = tan(angle)'),
        }),
    'drop': dict(
        scene='single_drop.py',
        doc="paper 2's drop test: e = sqrt(H/h0) of a seed dropped onto a plate",
        conditions={'wall_material': WALL_MATERIALS, 'drop_height': (0.005, 2.0)},
        defaults={'wall_material': 'steel', 'drop_height': 0.5},
        observables={
            'restitution': dict(range=(0.0, 1.0), unit='-', read=lambda r: r['e_rebound_mean'],
                                se=lambda r: r.get('e_rebound_se'),
                                each=lambda r: [d['e_rebound'] for d in r.get('drops', [])],
                                doc='orientation-mean sqrt(H/h0) (paper 2 eq. 5)'),
        }),
    'lift': dict(
        scene='cylinder_lift.py',
        doc="paper 1's bottomless conical-cylinder lift: the repose angle of the pile",
        conditions={'wall_material': WALL_MATERIALS, 'lift_speed': (0.005, 0.5)},
        defaults={'wall_material': 'steel'},
        observables={
            'repose_angle_deg': dict(range=(0.0, 90.0), unit='deg', read=lambda r: r['repose_angle_deg'],
                                     doc="paper 1's side-view image estimator (mean of 4 views): how paper 1 "
                                         "read its simulated piles"),
            'repose_angle_ruler_deg': dict(range=(0.0, 90.0), unit='deg', read=lambda r: _ruler(r),
                                           doc="the digital angle ruler, emulated on the pile file "
                                               "(seeddem/angle/ruler.py): how paper 1 read its physical piles"),
            'repose_angle_surface_deg': dict(range=(0.0, 90.0), unit='deg',
                                             read=lambda r: r['repose_angle_surface_deg'],
                                             doc='3-D cone fit to the height map (less scatter at smoke)'),
            'pile_height_mm': dict(range=(0.0, 500.0), unit='mm', read=lambda r: 1e3 * r['pile_height_m'],
                                   doc='pile height'),
            'base_radius_mm': dict(range=(0.0, 500.0), unit='mm', read=lambda r: 1e3 * r['base_radius_m'],
                                   doc='pile base radius'),
        }),
}

def _ruler(result):
    """The ruler reading of a lift result's pile file (computed once per result, kept in it)."""
    if 'repose_angle_ruler_deg' not in result:
        from seeddem.angle.measure import read_pile_csv
        from seeddem.angle.ruler import measure_ruler
        result['repose_angle_ruler_deg'] = measure_ruler(read_pile_csv(result['pile_csv']))['repose_angle_ruler_deg']
    return result['repose_angle_ruler_deg']


SINGLE_SCENES = ('single_incline.py', 'single_drop.py')
#: scenes where replicate r at two settings are NOT common random numbers: a fill is chaotic, so seed 1 at a
#: probe is uncorrelated with seed 1 at the centre (the single-seed tests keep their start orientations)
NO_CRN_SCENES = ('cylinder_lift.py',)
#: finite-difference step of mu_s in the lift. 0.08 gave a slope of 2.1 +- 19.8 deg/unit over 3 and 7 fills
#: (fill sd 2.5 deg); that noise, carried into sigma at the shift the baseline fit makes, hid the lift's
#: residuals (both cohesion cases: "no significant gap"). 0.3 spans that shift (+0.26 to +0.44 when the
#: incline absorbs cohesion) and cuts J's noise by 3.75x (docs/GAP_DIAGNOSIS_ANALYSIS.md section 6)
MUS_BULK_STEP = 0.3
SEED_SEED_PARAMS = ('mus_seed_seed', 'mur_seed_seed', 'e_seed_seed')   # no effect on one seed on a plate


@dataclass
class Theta:
    """A baseline parameter: sets ``sets`` (scene parameter names) to its value, only where the data
    point's conditions match ``when`` (e.g. {'wall_material': 'plexiglass'}); ``scale`` is the unit of the
    identifiability analysis (a singular value >= 1 pins a combination to better than +-1 scale unit),
    ``step`` the finite-difference step of the surrogate, ``bulk_step`` its step in the bulk scenes
    (``NO_CRN_SCENES``: every fill an independent draw, so the noise of J is fill sd / step)."""
    name: str
    sets: tuple
    start: float
    step: float
    lo: float
    hi: float
    scale: float
    when: dict = field(default_factory=dict)
    doc: str = ''
    bulk_step: float = None

    def step_for(self, scene):
        return self.bulk_step if self.bulk_step and scene in NO_CRN_SCENES else self.step

    def applies(self, scene, conditions):
        if any(conditions.get(k) != v for k, v in self.when.items()):
            return False
        if scene in SINGLE_SCENES and all(s in SEED_SEED_PARAMS for s in self.sets):
            return False
        return True

    def acts(self, scene, conditions, tier='smoke'):
        """Does it change the observables (a finite difference is needed)? Restitution does not act on a
        seed on a slowly tilting plate (its value is still set, so that runs stay the same settings)."""
        if scene == 'single_incline.py' and all(s.startswith('e_') for s in self.sets):
            return False
        if scene == 'cylinder_lift.py' and all(s.startswith('e_') for s in self.sets) and tier == 'smoke':
            return False          # cost: paper 1's screening (Table 3) gives e 0.4 -> 0.6 about -0.8 deg, below the
                                  # smoke lift's fill scatter; no finite difference is run for it there. At quick it
                                  # acts: the quick screening under edem_lever has C (e seed-seed 0.48 -> 0.72)
                                  # -2.46 deg, p 0.009 (docs/VALIDATION.md), about 1 deg per step of 0.1
        return self.applies(scene, conditions)


# the model's fixed settings per scene (its fidelity): the same seed clump in both single-seed tests
SCENE_FIXED = {
    'single_incline.py': {'fidelity': 'smoke', 'n_orientations': 3,
                          'template': 'geometry/templates/paper1_fit8.json'},
    'single_drop.py': {'fidelity': 'smoke', 'n_orientations': 32,
                       'template': 'geometry/templates/paper1_fit8.json'},
    'cylinder_lift.py': {'fidelity': 'smoke', 'n_seeds': 150},   # smoke tier (fit4, modulus x 0.001,
                                                                   # lift 0.05 m/s) with 150 seeds (cost; 100 seeds: too small a pile for the image estimator)
}
#: the diagnosis's tiers: what each changes in SCENE_FIXED. The single-seed tests do not see the pile's scale
#: and keep their settings; the lift at quick is the quick tier's pile (1000 fit4 seeds, modulus x 0.01, lift
#: 0.05 m/s, a ~37 mm pile instead of ~10 mm; both tiers keep fit4, so the shape effect's rounder clumps hold).
#: Its rest ends on the pile (rest_basis 'pile', as the full cone): over 29 quick piles -0.07 +- 0.04 deg from
#: the every-seed criterion, whose rest was 0.38 s of a 1.29 s lift (160 of 664 s wall) in the first gap run
TIERS = {'smoke': {}, 'quick': {'cylinder_lift.py': {'fidelity': 'quick', 'n_seeds': 1000, 'rest_basis': 'pile'}}}


def check_tier(tier):
    if tier not in TIERS:
        raise InputError('tier', 'must be one of %s, got %r' % (', '.join(TIERS), tier))
    return tier


def scene_fixed(scene, tier='smoke'):
    """The model's fixed settings of a scene at a tier of the diagnosis."""
    return dict(TIERS[check_tier(tier)].get(scene, SCENE_FIXED[scene]))


# settings that depend on a point's conditions. The incline in random poses: a seed either tips (1-12 deg)
# or slides (~27 deg), so 3 tilts per run scatter by ~10 deg and hide even the rounder clumps (shape's
# lambda 7.6 at 3 tilts, docs/GAP_DIAGNOSIS_ANALYSIS.md section 6); 12 tilts per run, still seconds
CONDITION_FIXED = {('single_incline.py', 'pose', 'random'): {'n_orientations': 12}}


def fixed_settings(scene, conditions, tier='smoke'):
    """The model's fixed settings of one run: the tier's, then what the point's conditions ask for."""
    P = scene_fixed(scene, tier)
    for (sc, key, value), extra in CONDITION_FIXED.items():
        if sc == scene and conditions.get(key) == value:
            P.update(extra)
    return P


BASE_OFF = {'mur_seed_seed': 0.0, 'mur_seed_wall': 0.0, 'law': 'hertz_mindlin', 'restitution_basis': 'edem'}

#: replicate runs per setting on the model side: (centre, finite-difference, effect probe). Single-seed tests
#: need one run per setting: their noise is the within-run scatter of 3 tilts / 32 drops. The lift (no common
#: random numbers: every fill is an independent draw) takes 8 centre fills, 4 per finite difference and 4 per
#: effect probe (plan item P3 of docs/GAP_DIAGNOSIS_ANALYSIS.md; shared by every case through the run cache)
REPLICATES = {'single_incline.py': (1, 1, 1), 'single_drop.py': (1, 1, 1), 'cylinder_lift.py': (8, 4, 4)}


def _tied():
    return [Theta('mus', ('mus_seed_seed', 'mus_seed_wall'), 0.56, 0.08, 0.05, 1.2, 0.1,
                  doc='static friction, seed-seed = seed-wall (every wall)', bulk_step=MUS_BULK_STEP),
            Theta('e', ('e_seed_seed', 'e_seed_wall'), 0.50, 0.10, 0.1, 0.95, 0.1,
                  doc='restitution (EDEM basis), seed-seed = seed-wall')]


def _per_material(materials):
    th = [Theta('mus_seed_seed', ('mus_seed_seed',), 0.56, 0.08, 0.05, 1.2, 0.1, doc='seed-seed friction',
                bulk_step=MUS_BULK_STEP),
          Theta('e_seed_seed', ('e_seed_seed',), 0.50, 0.10, 0.1, 0.95, 0.1, doc='seed-seed restitution')]
    for m in materials:
        if m == 'steel':
            continue          # steel: the wall table (paper 1: mu_s 0.56, e 0.50), not a free parameter
        th.append(Theta('mus_wall[%s]' % m, ('mus_seed_wall',), 0.56, 0.08, 0.05, 1.2, 0.1,
                        when={'wall_material': m}, doc='seed-%s friction (start: the steel value)' % m,
                        bulk_step=MUS_BULK_STEP))
        th.append(Theta('e_wall[%s]' % m, ('e_seed_wall',), 0.50, 0.10, 0.1, 0.95, 0.1,
                        when={'wall_material': m}, doc='seed-%s restitution (start: the steel value)' % m))
    return th


MODELS = {
    'tied': dict(doc='one friction and one restitution for every contact (seed-seed = seed-wall); '
                     'start mu_s 0.56, e 0.50 (paper 1 steel mid-levels)', thetas=lambda mats: _tied(),
                 fixed={}),
    'per_material': dict(doc='seed-seed mu_s and e, plus a seed-wall mu_s and e per wall material of the '
                             'data (steel: the wall table, fixed); all start at the steel values',
                         thetas=_per_material, fixed={'mus_seed_wall': 0.56, 'e_seed_wall': 0.50}),
}


# ---------------------------------------------------------------------------------------------------
# effect library
# ---------------------------------------------------------------------------------------------------
ROUNDER = {   # shape effect: level -> template, per scene (0 = the model's seed clump)
    'single_incline.py': ('paper1_fit8', 'paper1_fit4', 'paper1_fit2'),
    'single_drop.py': ('paper1_fit8', 'paper1_fit4', 'paper1_fit2'),
    'cylinder_lift.py': ('paper1_fit4', 'paper1_fit2', 'paper1_fit1'),
}


def _apply_mur(P, s, scene):
    P['mur_seed_seed'] = s
    P['mur_seed_wall'] = s


def _apply_wall(P, s, scene):
    P['mus_seed_wall'] = P['mus_seed_wall'] + s


def _apply_coh(P, s, scene):
    P['cohesion_bond'] = s
    if scene == 'cylinder_lift.py':
        P['cohesion_period'] = 5


def _apply_size(P, s, scene):
    if scene == 'cylinder_lift.py':
        P['size_sd'] = s


def _apply_shape(P, s, scene):
    lv = int(round(s))
    if abs(s - lv) > 1e-9:
        raise ValueError('shape: the roundness level is discrete (0, 1, 2), got %r' % s)
    P['template'] = 'geometry/templates/%s.json' % ROUNDER[scene][lv]


def _apply_mass(P, s, scene):
    lv = int(round(s))
    if abs(s - lv) > 1e-9 or lv not in (0, 1):
        raise ValueError('mass_basis: the level is discrete (0 = sphere union, 1 = mesh), got %r' % s)
    P['mass_basis'] = ('union', 'mesh')[lv]


@dataclass
class Effect:
    name: str
    param: str
    lo: float
    hi: float
    probes: tuple                  # levels simulated on the model side (single-seed scenes)
    lift_probes: tuple             # levels simulated in the lift (expensive: fewer)
    apply: object
    scenes: tuple                  # scenes where it acts at all (elsewhere its signature is exactly 0)
    doc: str
    discrete: bool = False

    def probes_for(self, scene):
        if scene not in self.scenes:
            return ()
        return self.lift_probes if scene == 'cylinder_lift.py' else self.probes


ALL = ('single_incline.py', 'single_drop.py', 'cylinder_lift.py')
EFFECTS = {
    'rolling_resistance': Effect(
        'rolling_resistance', 'mur', 0.0, 0.12, (0.10,), (0.06,), _apply_mur, ALL,
        'rolling friction mu_r (the scene\'s rolling_model, default edem_lever; seed-seed and seed-wall; the baseline has none)'),
    'shape': Effect(
        'shape', 'roundness', 0.0, 2.0, (1.0, 2.0), (1.0,), _apply_shape, ALL,
        'a rounder seed than the model clump: level 1 / 2 = one / two steps coarser sphere fit '
        '(single tests fit8 -> fit4 -> fit2, lift fit4 -> fit2 -> fit1 = sphere)', discrete=True),
    'size_dispersion': Effect(
        'size_dispersion', 'size_sd', 0.0, 0.25, (), (0.2,), _apply_size, ('cylinder_lift.py',),
        'seed-to-seed size spread: relative sd of the size scale (cylinder_lift size_sd; a single seed '
        'on a plate does not see it)'),
    'moisture_cohesion': Effect(
        'moisture_cohesion', 'bond', 0.0, 0.3, (0.15,), (0.1,), _apply_coh, ALL,
        'liquid-bridge attraction per contact in seed weights (contact_laws cohesion_bond; rupture 0.2 mm)'),
    'wall_friction': Effect(
        'wall_friction', 'dmus_wall', 0.0, 0.4, (0.3,), (0.2,), _apply_wall, ALL,
        'seed-wall friction above seed-seed friction: mu_s,wall = mu_s,seed-seed + dmus_wall (every wall)'),
    'mass_basis': Effect(
        'mass_basis', 'mesh_mass', 0.0, 1.0, (1.0,), (1.0,), _apply_mass, ALL,
        "the real seed's mass and inertia (its mesh's) instead of the model's multi-sphere union (EDEM's rule, "
        "the baseline): level 1 = mesh", discrete=True),
}
# pile scale is not an effect of the library: it is fixed by the tier (TIERS); the tier offsets of the lift
# (seeddem/lift/tier_offsets.py) say what a tier's pile is worth against paper 1's full cone


def effect_names():
    return list(EFFECTS)
