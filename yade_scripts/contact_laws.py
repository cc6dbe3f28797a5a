"""Contact laws of the seed scenes: one module, one mapping from the study's parameters to YADE.

(yade + numpy + stdlib only; the restitution maths at the top needs no YADE, so the analysis side can
import this module too.)

Usage in a scene::

    import contact_laws
    C = contact_laws.build(P)            # P: validated params (scene_params.CONTACT keys); makes O.materials
    cid = seedclumps.add_seed(T, pos, ori, C.seed_mat, density=P['density_seed'])
    C.prepare_clump(cid)                 # after every add_seed (damping mass = clump mass)
    O.engines = C.engines(kinematic=[...], extra=[...], gravity=(0, 0, -9.81))
    O.dt = C.time_step(P['dt_factor'])
    result['contact_law'] = C.describe()

Two laws (docs/CONTACT_LAWS.md has the full story, with measurements):

``hertz_mindlin`` -- FrictMat + Ip2_FrictMat_FrictMat_MindlinPhys + Law2_ScGeom_MindlinPhys_Mindlin(
    includeMoment=True), i.e. paper 1's (EDEM's) Hertz-Mindlin. Per contact a PyRunner sets the pair's exact
    Hertz/Mindlin coefficients (kno = 4/3 E* sqrt(R*), kso = 8 G* sqrt(R*): YADE averages the two shear moduli,
    which makes seed-steel kso ~50x too stiff) and the rolling spring of ``rolling_model``.
``linear`` -- ViscElMat + Ip2_ViscElMat_ViscElMat_ViscElPhys + Law2_ScGeom_ViscElPhys_Basic: paper 2's
    linear spring-dashpot (kn, ks, cn, cs per pair); the rolling spring of ``rolling_model`` is applied by a
    PyRunner as permanent torques (ViscEl's own mR is viscous, proportional to the angular velocity).

Rolling friction (``rolling_model``, ROLLING_MODELS below): ``edem_standard`` is EDEM's standard rolling
friction exactly (a per-body constant torque, Python every step); ``edem_lever`` its torque magnitude and lever
as a capped spring (C++ for hertz_mindlin; the default); ``epsd`` the same spring with the member-sphere radius.
A new contact carries no rolling moment until the PyRunner has set it up (Ip2 krot = 0), and a pair with
mu_r = 0 keeps none.

Radii: R* (Hertz) and the epsd rolling cap R are r1 r2/(r1 + r2) for seed-seed member spheres and the member
sphere radius r at a wall (facets and walls are built with ``hertzian=True``, so YADE does not use its
R_facet = 2 r). Restitution: see ``restitution_basis`` below and ``pair_damping``.
"""
import json
import math
import os

import numpy as np

LAWS = ('hertz_mindlin', 'linear')
BASES = ('clump', 'contact', 'edem')
#: rolling friction models (docs/CONTACT_LAWS.md section 7):
#:  edem_standard - EDEM's standard rolling friction, exact: on each body i of a contact the constant torque
#:                  -mu_r |Fn| R_i w_i/|w_i|, R_i = |contact point - centre of mass of body i|, twist included,
#:                  no spring; Python every step (single-body tests, small scenes: it costs ~20 us per contact)
#:  edem_lever    - EDEM's torque magnitude and lever as YADE's C++ elastic-plastic spring on the relative bending
#:                  rotation, capped at mu_r R_c |Fn| with R_c = the mean distance of the contact point from the
#:                  two bodies' centres of mass (from the body at a wall), fixed when the contact is set up;
#:                  no twist resistance. The cheap form used for piles and meters.
#:  epsd          - the elastic-plastic spring capped at mu_r R |Fn| with R = r1 r2/(r1 + r2) of the member
#:                  spheres (r at a wall): LIGGGHTS-like; the cross-code check keeps it
ROLLING_MODELS = ('edem_standard', 'edem_lever', 'epsd')

# Wall materials. Moduli and densities are handbook values (steel: paper 1); mus and e are paper 2's
# Tables 2 and 3 where the paper measured them; mur has no source for any material but steel, so
# paper 1's steel mid-level (Table 1, factor H) is used for all. Used when P leaves e/mus/mur_seed_wall
# unset (None); a value given in P always wins.
WALLS = {
    'steel': dict(shear_modulus=7.0e10, poisson=0.29, density=8000.0, mus=0.56, e=0.50, mur=0.020,
                  source='paper 1: stainless steel G 70 GPa, nu 0.29, rho 8000; mus/e/mur = paper 1 '
                         'Table 1 mid-levels (G, F, H)'),
    'aluminium': dict(shear_modulus=2.6e10, poisson=0.33, density=2700.0, mus=0.35, e=0.46, mur=0.020,
                      source='handbook Al (E 69 GPa); mus paper 2 Table 2, e Table 3; mur: steel value'),
    'plexiglass': dict(shear_modulus=1.2e9, poisson=0.37, density=1190.0, mus=0.73, e=0.51, mur=0.020,
                       source='handbook PMMA (E 3.3 GPa); mus paper 2 Table 2, e Table 3; mur: steel value'),
    'plastic': dict(shear_modulus=8.5e8, poisson=0.35, density=1050.0, mus=0.42, e=0.51, mur=0.020,
                    source='generic ABS (E 2.3 GPa); mus paper 2 Table 2; e not measured in paper 2: '
                           'plexiglass value; mur: steel value'),
    'brush': dict(shear_modulus=1.8e7, poisson=0.40, density=1150.0, mus=0.57, e=0.22, mur=0.020,
                  source='effective modulus of a nylon bristle bed (guess, E 50 MPa; bristles bend); '
                         'mus paper 2 Table 2, e Table 3; mur: steel value'),
}

CALIBRATION_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'restitution_calibration.json')
_FLAG = 1e-300          # hertz_mindlin: MindlinPhys.ktw value that marks a contact as already set up
_LIN_FLAG = 2           # linear: ViscElPhys.mRtype value that marks it (mR stays 0, so mRtype is unused)
_HOOK = '_contact_laws_step'
BEHIND_WALL = 0.05        # cohesion: a seed-wall bridge whose seed is this share of the rupture gap behind the
                          # wall plane, with no contact, has lost its wall


# ---------------------------------------------------------------------------------------------
# restitution: coefficient <-> damping, for one sphere hitting a wall (exact, with YADE's rule that
# the total normal force is floored at zero: no viscous attraction)
# ---------------------------------------------------------------------------------------------
def beta_edem(e):
    """EDEM/Tsuji/paper 2 (eq. 8) damping ratio: -ln e / sqrt(ln^2 e + pi^2)."""
    if e >= 1.0:
        return 0.0
    lg = math.log(e)
    return -lg / math.sqrt(lg * lg + math.pi ** 2)


def linear_restitution(zeta):
    """e of a linear spring-dashpot, damping ratio zeta = c / (2 sqrt(k m)), force floored at 0
    (Schwager & Poeschel 2007; the same closed form as YADE's ViscoelasticPM get_en_from_cn)."""
    z = float(zeta)
    if z <= 0:
        return 1.0
    if z < 1.0:
        w = math.sqrt(1.0 - z * z)
        if z < 1.0 / math.sqrt(2.0):
            return math.exp(-z / w * (math.pi - math.atan(2 * z * w / (w * w - z * z))))
        if z > 1.0 / math.sqrt(2.0):
            return math.exp(-z / w * math.atan(-2 * z * w / (w * w - z * z)))
        return math.exp(-z / w * math.pi / 2)
    if z == 1.0:
        z += 1e-9
    W = math.sqrt(z * z - 1.0)
    return math.exp(-z / W * math.log((z + W) / (z - W)))


def _bisect(f, target, lo, hi, n=80):
    """x in [lo, hi] with f(x) = target for a decreasing f."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def linear_zeta_for(e):
    """Damping ratio that gives restitution e for the linear law (inverse of linear_restitution)."""
    if e >= 1.0:
        return 0.0
    return _bisect(linear_restitution, e, 0.0, 50.0)


_HM_TABLE = None


def _hm_table():
    """e(beta) for YADE's Hertz-Mindlin damping, tabulated once by integrating the dimensionless
    impact u'' = -max(0, u^1.5 + 2 beta sqrt(1.5) u^0.25 u'), u(0) = 0, u'(0) = 1 (RK4, all betas at
    once). YADE: Fn = kno d^1.5 + cn d', cn = 2 betan sqrt(m kn), kn = 1.5 kno sqrt(d); e does not
    depend on kno, m or the impact speed."""
    global _HM_TABLE
    if _HM_TABLE is None:
        beta = np.concatenate([np.linspace(0.0, 0.5, 201)[:-1], np.linspace(0.5, 3.0, 126)])
        c = 2.0 * beta * math.sqrt(1.5)
        u = np.zeros_like(beta)
        v = np.ones_like(beta)
        e = np.full_like(beta, np.nan)
        h = 2e-3

        def acc(u, v):
            up = np.maximum(u, 0.0)
            return -np.maximum(0.0, up ** 1.5 + c * up ** 0.25 * v)

        live = np.ones(beta.shape, bool)
        for _ in range(200000):
            k1u, k1v = v, acc(u, v)
            k2u, k2v = v + 0.5 * h * k1v, acc(u + 0.5 * h * k1u, v + 0.5 * h * k1v)
            k3u, k3v = v + 0.5 * h * k2v, acc(u + 0.5 * h * k2u, v + 0.5 * h * k2v)
            k4u, k4v = v + h * k3v, acc(u + h * k3u, v + h * k3v)
            un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
            vn = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            done = live & (un <= 0.0) & (vn < 0.0)
            if done.any():
                e[done] = -vn[done]
                live &= ~done
            u = np.where(live, un, u)
            v = np.where(live, vn, v)
            if not live.any():
                break
        _HM_TABLE = (beta, e)
    return _HM_TABLE


def hm_restitution(betan):
    """e of YADE's Hertz-Mindlin contact for a given betan (table interpolation)."""
    b, e = _hm_table()
    return float(np.interp(betan, b, e))


def hm_beta_for(e):
    """betan that gives restitution e with YADE's Hertz-Mindlin damping (inverse of hm_restitution)."""
    if e >= 1.0:
        return 0.0
    b, ee = _hm_table()
    if e < ee[-1]:
        raise ValueError('restitution %.3g is below what Hertz-Mindlin damping reaches (%.3g)' % (e, ee[-1]))
    return float(np.interp(e, ee[::-1], b[::-1]))


# ---------------------------------------------------------------------------------------------
# clump calibration: e_clump(e_contact) measured by single_drop (see calibrate_restitution.py)
# ---------------------------------------------------------------------------------------------
def load_calibration(path=CALIBRATION_FILE):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError:
        return {}


def template_key(template):
    """(name, sphere signature) of a template dict; the signature detects regenerated templates."""
    sph = np.asarray(template['spheres'], float)
    sig = '%d:%.6e' % (len(sph), float(np.sum(np.abs(sph)) + np.sum(sph[:, 3] ** 3)))
    return template['name'], sig


def calibration_for(law, template, table=None):
    """The calibration entry of this law and template, or None."""
    table = load_calibration() if table is None else table
    if template is None or template == 'sphere':
        return None
    name, sig = template_key(template)
    return table.get(law, {}).get(name)


def clump_curve(entry, modulus_scale):
    """(e_contact, e_clump, note) of a calibration entry at this modulus_scale: the tabulated curve, or
    the two neighbouring curves interpolated in log(modulus_scale); clamped outside the table."""
    curves = sorted(entry['curves'], key=lambda c: c['modulus_scale'])
    ec = np.asarray(curves[0]['e_contact'], float)
    sc = [c['modulus_scale'] for c in curves]
    if modulus_scale <= sc[0] or modulus_scale >= sc[-1]:
        c = curves[0] if modulus_scale <= sc[0] else curves[-1]
        note = 'curve at modulus_scale %g' % c['modulus_scale']
        if abs(math.log(modulus_scale / c['modulus_scale'])) > 1e-9:
            note += ' (outside the table: nearest used)'
        return ec, np.asarray(c['e_clump'], float), note
    k = int(np.searchsorted(sc, modulus_scale)) - 1
    w = math.log(modulus_scale / sc[k]) / math.log(sc[k + 1] / sc[k])
    eh = (1 - w) * np.asarray(curves[k]['e_clump'], float) + w * np.asarray(curves[k + 1]['e_clump'], float)
    return ec, eh, 'interpolated between modulus_scale %g and %g' % (sc[k], sc[k + 1])


def contact_e_for_clump(e, entry, modulus_scale):
    """The contact-level restitution that makes the clump's orientation-mean rebound equal e
    (inverse interpolation of the tabulated, monotone curve); returns (e_contact, clamped, note)."""
    ec, eh, note = clump_curve(entry, modulus_scale)
    order = np.argsort(ec)
    ec, eh = ec[order], np.maximum.accumulate(eh[order])   # monotone (the e < 0.1 end is noisy)
    keep = np.concatenate([[True], np.diff(eh) > 0])
    ec, eh = ec[keep], eh[keep]
    clamped = bool(e > eh[-1] or e < eh[0])
    return float(np.interp(e, eh, ec)), clamped, note


# ---------------------------------------------------------------------------------------------
# pair parameters
# ---------------------------------------------------------------------------------------------
def _young(G, nu):
    return 2.0 * G * (1.0 + nu)


def _estar(E1, n1, E2, n2):
    return 1.0 / ((1 - n1 * n1) / E1 + (1 - n2 * n2) / E2)


def _gstar(G1, n1, G2, n2):
    return 1.0 / ((2 - n1) / G1 + (2 - n2) / G2)


def _yade_wall_for(Es, ns, Estar, Gstar):
    """Wall (young, poisson) for which YADE's Ip2_FrictMat_FrictMat_MindlinPhys, which uses E* but the
    *mean* of the two shear moduli, gives the true seed-wall kno and kso already on a contact's first
    step. Returns None when no Poisson ratio in (-1, 0.999) does it (then only the PyRunner fixes kso)."""
    A = 1.0 / Estar - (1 - ns * ns) / Es           # = (1 - nu_w^2) / E_w
    if A <= 0:
        return None
    Gs = Es / (2 * (1 + ns))
    B = 2.0 * Gstar
    den = B - 1.0 / (2 * A)
    if den == 0:
        return None
    x = (4 * B - B * ns - Gs - 1.0 / (2 * A)) / den
    if not -1.0 < x < 0.999:
        return None
    return (1 - x * x) / A, x


class Pair:
    """Parameters of one material pair (seed-seed or seed-<wall>)."""

    def __init__(self, name, mus, mur, e, e_source):
        self.name, self.mus, self.mur, self.e, self.e_source = name, mus, mur, e, e_source
        self.e_contact = e
        self.clamped = False

    def as_dict(self):
        return {k: v for k, v in self.__dict__.items() if not k.startswith('_')}


class ContactLaw:
    def __init__(self, P, template=None, reuse_materials=False):
        from yade import O, FrictMat, ViscElMat
        self.P = P
        self._reuse = bool(reuse_materials)
        self.law = P['law']
        if self.law not in LAWS:
            raise ValueError('law: must be one of %s, got %r' % (', '.join(LAWS), self.law))
        self.basis = P.get('restitution_basis', 'edem')
        self.scale = float(P['modulus_scale'])
        self.period = int(P.get('pair_fix_period', 1))
        self.kr = float(P.get('krot', 1e-2)) * self.scale
        self.rolling = P.get('rolling_model', 'epsd')
        if self.rolling not in ROLLING_MODELS:
            raise ValueError('rolling_model: must be one of %s, got %r' % (', '.join(ROLLING_MODELS), self.rolling))
        self.mass_basis = P.get('mass_basis', 'mesh')
        self.warnings = []
        self.template = self._template(P, template)
        self.calib = None
        if self.basis == 'clump':
            self.calib = calibration_for(self.law, self.template)
            if self.calib is None and isinstance(self.template, dict):
                self.warnings.append('restitution_basis clump: no calibration for law %s, template %s in '
                                     '%s; the contact basis is used' % (self.law, self.template['name'],
                                                                        os.path.basename(CALIBRATION_FILE)))
            elif self.calib is not None and self.calib.get('signature') != template_key(self.template)[1]:
                self.warnings.append('restitution calibration of %s was made for a different sphere set '
                                     '(template regenerated?): rerun calibrate_restitution.py'
                                     % self.template['name'])
        # seed material
        self.rho = float(P['density_seed'])
        self.nu_s = float(P['poisson_seed'])
        self.G_s = float(P['shear_modulus_seed']) * self.scale
        self.E_s = _young(self.G_s, self.nu_s)
        self.m_seed = None
        if self.template is not None and self.template != 'sphere':
            import seedclumps
            self.m_seed = seedclumps.seed_mass(self.template, density=self.rho, basis=self.mass_basis)
        self.ss = Pair('seed_seed', P['mus_seed_seed'], P['mur_seed_seed'], P['e_seed_seed'], 'P')
        self.walls = {}          # material id -> Pair
        self.wall_names = {}     # material id -> name
        if self._reuse:
            self.seed_mat = self._material_id('seed')
        elif self.law == 'hertz_mindlin':
            self.seed_mat = O.materials.append(FrictMat(
                young=self.E_s, poisson=self.nu_s, density=self.rho,
                frictionAngle=math.atan(self.ss.mus), label='seed'))
        else:
            self.seed_mat = O.materials.append(ViscElMat(
                kn=1.0, ks=1.0, cn=0.0, cs=0.0, density=self.rho, young=self.E_s, poisson=self.nu_s,
                frictionAngle=math.atan(self.ss.mus), mR=0.0, label='seed'))
        self._setup_pair(self.ss, None)
        self.wall_mat = self.add_wall_material(P['wall_material'], e=P.get('e_seed_wall'),
                                               mus=P.get('mus_seed_wall'), mur=P.get('mur_seed_wall'))
        self._binfo = {}
        self._S = {}
        self._torqued = set()
        self._t_last = None
        self.n_setup = 0
        self.lever_stats = {'ss': [0, 0.0], 'sw': [0, 0.0]}
        self._engines_made = False

    # -- construction ---------------------------------------------------------------------------
    @staticmethod
    def _material_id(label):
        from yade import O
        for m in O.materials:
            if m.label == label:
                return m.id
        raise ValueError('reuse_materials: no material labelled %r in the loaded scene' % label)

    def rebind(self):
        """After O.load of a scene saved with these engines: re-register the PyRunner's hook (it is a
        Python function, not saved). Contacts already set up keep their values; the linear law's rolling
        moments restart from zero."""
        import __main__
        __main__.__dict__[_HOOK] = self._step_hm if self.law == 'hertz_mindlin' else self._step_linear
        if self.rolling == 'edem_standard':
            self.edem_limited = getattr(self, 'edem_limited', 0)
            __main__.__dict__[_HOOK + '_edem'] = self._step_edem_standard

    @staticmethod
    def _template(P, template):
        if isinstance(template, dict) or template == 'sphere':
            return template
        path = template if template is not None else P.get('template')
        if not path:
            return None
        import seedclumps
        return seedclumps.load_template(path)

    def add_wall_material(self, name, e=None, mus=None, mur=None):
        """Create a wall material (table defaults for e, mus, mur unless given); return its id.
        Call before engines()."""
        from yade import O, FrictMat, ViscElMat
        if getattr(self, "_engines_made", False):
            raise RuntimeError('add_wall_material must be called before engines()')
        if name not in WALLS:
            raise ValueError('wall_material: must be one of %s, got %r' % (', '.join(WALLS), name))
        W = WALLS[name]
        pair = Pair('seed_' + name,
                    W['mus'] if mus is None else mus, W['mur'] if mur is None else mur,
                    W['e'] if e is None else e,
                    'table' if e is None else 'P')
        pair.mus_source = 'table' if mus is None else 'P'
        pair.mur_source = 'table' if mur is None else 'P'
        W = dict(W)
        if name == self.P.get('wall_material'):     # the scene's wall: moduli may be given (cross-code checks)
            for key, table_key in (('shear_modulus_wall', 'shear_modulus'), ('poisson_wall', 'poisson')):
                if self.P.get(key) is not None:
                    W[table_key] = float(self.P[key])
                    W['source'] = W['source'] + '; %s = %g from the parameters' % (table_key, W[table_key])
        Gw = W['shear_modulus'] * self.scale
        Ew = _young(Gw, W['poisson'])
        pair.wall = dict(name=name, shear_modulus_Pa=Gw, young_Pa=Ew, poisson=W['poisson'],
                         density=W['density'], source=W['source'])
        if self.law == 'hertz_mindlin':
            pair.E_star = _estar(self.E_s, self.nu_s, Ew, W['poisson'])
            pair.G_star = _gstar(self.G_s, self.nu_s, Gw, W['poisson'])
            eff = _yade_wall_for(self.E_s, self.nu_s, pair.E_star, pair.G_star)
            if eff is None:
                ym, pm = Ew, W['poisson']
                pair.yade_material = 'true moduli (kso fixed by the PyRunner only)'
            else:
                ym, pm = eff
                pair.yade_material = 'effective young %.4g Pa, poisson %.4f (YADE Ip2 then gives the true ' \
                                     'kno and kso)' % (ym, pm)
            mid = self._material_id(name) if self._reuse else O.materials.append(FrictMat(
                young=ym, poisson=pm, density=W['density'], frictionAngle=math.atan(pair.mus), label=name))
        elif self._reuse:
            mid = self._material_id(name)
        else:
            mid = O.materials.append(ViscElMat(kn=1.0, ks=1.0, cn=0.0, cs=0.0, density=W['density'],
                                               young=Ew, poisson=W['poisson'],
                                               frictionAngle=math.atan(pair.mus), mR=0.0, label=name))
        self._setup_pair(pair, mid)
        self.walls[mid] = pair
        self.wall_names[mid] = name
        if self.law == 'linear':
            self._linear_material_defaults()
        return mid

    def _setup_pair(self, pair, wall_mid):
        P = self.P
        # restitution actually asked of one contact
        if self.basis == 'clump' and self.calib is not None:
            pair.e_contact, pair.clamped, self.calib_note = contact_e_for_clump(pair.e, self.calib, self.scale)
            if pair.clamped:
                self.warnings.append('%s: e %.3g is outside what the clump reaches (calibration); clamped'
                                     % (pair.name, pair.e))
        else:
            pair.e_contact = pair.e
        if self.law == 'hertz_mindlin':
            if wall_mid is None:
                pair.E_star = self.E_s / (2 * (1 - self.nu_s ** 2))
                pair.G_star = self.G_s / (2 * (2 - self.nu_s))
            if self.basis == 'edem':
                pair.betan = math.sqrt(5.0 / 6.0) * beta_edem(pair.e)
            else:
                e_min = _hm_table()[1][-1]
                if pair.e_contact < e_min:
                    self.warnings.append('%s: e %.3g is below what Hertz-Mindlin damping reaches; %.3g used'
                                         % (pair.name, pair.e_contact, e_min))
                pair.betan = hm_beta_for(max(pair.e_contact, e_min))
            pair.betas = pair.betan
            pair.e_single_sphere = hm_restitution(pair.betan)
            pair.krot = self.kr if pair.mur > 0 and self.rolling != 'edem_standard' else 0.0
        else:
            ss = wall_mid is None
            pair.kn = float(P['kn_seed_seed' if ss else 'kn_seed_wall']) * self.scale
            pair.ks = float(P['ks_seed_seed' if ss else 'ks_seed_wall']) * self.scale
            if P.get('linear_input', 'stiffness_e') == 'kn_ks_cn_cs':
                # given dashpots; scaled by sqrt(modulus_scale) so that the damping ratio (and e) is kept
                pair.cn_given = float(P['cn_seed_seed' if ss else 'cn_seed_wall']) * math.sqrt(self.scale)
                pair.cs_given = float(P['cs_seed_seed' if ss else 'cs_seed_wall']) * math.sqrt(self.scale)
                pair.zeta = None
                pair.e_source = 'implied by the given cn'
            else:
                pair.zeta = beta_edem(pair.e) if self.basis == 'edem' else linear_zeta_for(pair.e_contact)
            pair.krot = self.kr if pair.mur > 0 and self.rolling != 'edem_standard' else 0.0
        if self.rolling == 'epsd':
            pair.R_rolling = 'r1 r2/(r1 + r2) of the member spheres' if wall_mid is None else \
                'member sphere radius r'
        elif self.rolling == 'edem_lever':
            pair.R_rolling = 'mean distance of the contact point from the centres of mass of the contact\'s ' \
                             'seeds (fixed at its set-up)'
        else:
            pair.R_rolling = 'distance of the contact point from each seed\'s centre of mass (every step)'

    def _m0(self, ss):
        if self.m_seed is None:
            return None
        return self.m_seed / 2 if ss else self.m_seed

    def _linear_damping(self, pair, m0):
        if pair.zeta is None:
            return pair.cn_given, pair.cs_given
        return 2 * pair.zeta * math.sqrt(pair.kn * m0), 2 * pair.zeta * math.sqrt(pair.ks * m0)

    def _linear_material_defaults(self):
        """ViscElMat values whose series combination (YADE: k1 k2/(k1 + k2)) gives the seed-seed and,
        where possible, the seed-wall pair values on a contact's first step, for the nominal seed mass.
        The PyRunner sets the exact per-pair (and per-mass) values afterwards."""
        from yade import O
        ms = O.materials[self.seed_mat]
        m0 = self._m0(True) or 1e-5
        cn, cs = self._linear_damping(self.ss, m0)
        seedv = dict(kn=2 * self.ss.kn, ks=2 * self.ss.ks, cn=2 * cn, cs=2 * cs)
        for k, v in seedv.items():
            setattr(ms, k, v)
        for mid, pair in self.walls.items():
            mw = O.materials[mid]
            cnw, csw = self._linear_damping(pair, (self._m0(False) or 2e-5))
            for k, target in (('kn', pair.kn), ('ks', pair.ks), ('cn', cnw), ('cs', csw)):
                s = seedv[k]
                if target <= 0:
                    val = 0.0 if s == 0 else 1e-300
                elif s == 0 or target >= s:
                    val = 0.0        # 0 = "rigid" in YADE's series rule: the pair gets the seed value
                else:
                    val = 1.0 / (1.0 / target - 1.0 / s)
                setattr(mw, k, val)

    # -- bodies ---------------------------------------------------------------------------------
    def prepare_clump(self, cid):
        """Call after seedclumps.add_seed (or for a plain sphere body): the members' state.mass is set to
        the clump mass, so that YADE's contact damping uses the body's mass (as EDEM/LIGGGHTS do)."""
        from yade import O
        b = O.bodies[cid]
        m = b.state.mass
        if b.isClump:
            for mid in b.shape.members.keys():
                O.bodies[mid].state.mass = m
        if self.m_seed is None:
            self.m_seed = m
            if self.law == 'linear':
                self._linear_material_defaults()
        self._binfo.pop(cid, None)

    def _info(self, bid):
        """(material id, sphere radius or 0, dynamic body id or -1, body mass) of a body, cached."""
        inf = self._binfo.get(bid)
        if inf is None:
            from yade import O, Sphere
            b = O.bodies[bid]
            r = b.shape.radius if isinstance(b.shape, Sphere) else 0.0
            if b.isClumpMember:
                dyn = b.clumpId
                m = O.bodies[dyn].state.mass
            elif b.dynamic:
                dyn, m = bid, b.state.mass
            else:
                dyn, m = -1, 0.0
            inf = (b.material.id, r, dyn, m)
            self._binfo[bid] = inf
        return inf

    def _pair_of(self, i1, i2):
        """(Pair, R*, is_seed_seed, m0) for the two bodies of a contact."""
        mat1, r1, d1, m1 = i1
        mat2, r2, d2, m2 = i2
        if mat1 == self.seed_mat and mat2 == self.seed_mat and r1 > 0 and r2 > 0:
            R = r1 * r2 / (r1 + r2)
            m0 = m1 * m2 / (m1 + m2) if (d1 >= 0 and d2 >= 0) else max(m1, m2)
            return self.ss, R, True, m0
        wall = mat2 if mat1 == self.seed_mat else mat1
        pair = self.walls.get(wall, self.walls[self.wall_mat])
        R = r2 if mat1 != self.seed_mat else r1
        if R <= 0:
            R = max(r1, r2)
        m0 = m1 * m2 / (m1 + m2) if (d1 >= 0 and d2 >= 0 and m1 > 0 and m2 > 0) else max(m1, m2)
        return pair, R, False, m0

    # -- engines --------------------------------------------------------------------------------
    def _mm(self, attr, ss_value=None):
        """MatchMaker over every material pair (YADE needs all pairs for en/betan/frictAngle)."""
        from yade import MatchMaker
        mats = [self.seed_mat] + list(self.walls)
        rows = []
        for a in range(len(mats)):
            for b in range(a, len(mats)):
                ma, mb = mats[a], mats[b]
                if ma == self.seed_mat and mb == self.seed_mat:
                    p = self.ss
                elif ma == self.seed_mat:
                    p = self.walls[mb]
                else:
                    p = self.walls[mb if mb != self.seed_mat else ma]
                v = attr(p)
                rows.append((ma, mb, v))
        return MatchMaker(matches=tuple(rows))

    def engines(self, kinematic=(), extra=(), gravity=(0, 0, -9.81)):
        """ForceResetter, collider, InteractionLoop, the per-pair PyRunner, *kinematic, *extra,
        NewtonIntegrator(damping=0, label='newton')."""
        import __main__
        from yade import (ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Facet_Aabb, Bo1_Wall_Aabb,
                          InteractionLoop, Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom,
                          Ig2_Wall_Sphere_ScGeom, Ip2_FrictMat_FrictMat_MindlinPhys,
                          Law2_ScGeom_MindlinPhys_Mindlin, Ip2_ViscElMat_ViscElMat_ViscElPhys,
                          Law2_ScGeom_ViscElPhys_Basic, PyRunner, NewtonIntegrator)
        self._engines_made = True
        igs = [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(hertzian=True),
               Ig2_Wall_Sphere_ScGeom(hertzian=True)]
        fric = self._mm(lambda p: math.atan(p.mus))
        if self.law == 'hertz_mindlin':
            ip2 = Ip2_FrictMat_FrictMat_MindlinPhys(
                frictAngle=fric, betan=self._mm(lambda p: p.betan), betas=self._mm(lambda p: p.betas),
                krot=0.0, ktwist=0.0, eta=0.0)   # a new contact has no rolling moment until it is set up
            law2 = Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=self.rolling != 'edem_standard', label='law2')
            step = self._step_hm
        else:
            ip2 = Ip2_ViscElMat_ViscElMat_ViscElPhys(frictAngle=fric)
            law2 = Law2_ScGeom_ViscElPhys_Basic(label='law2')
            step = self._step_linear
        __main__.__dict__[_HOOK] = step
        return ([ForceResetter(),
                 InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb(), Bo1_Wall_Aabb()], label='collider'),
                 InteractionLoop(igs, [ip2], [law2], label='iloop'),
                 PyRunner(command=_HOOK + '()', iterPeriod=self.period, label='pairRunner')]
                + self._edem_standard_engines()
                + self._cohesion_engines()
                + list(kinematic) + list(extra)
                + [NewtonIntegrator(damping=0.0, gravity=gravity, label='newton')])

    def _edem_standard_engines(self):
        """edem_standard: its torque PyRunner, every step (after the InteractionLoop, before Newton)."""
        if self.rolling != 'edem_standard':
            return []
        import __main__
        from yade import PyRunner
        self.edem_limited = 0
        __main__.__dict__[_HOOK + '_edem'] = self._step_edem_standard
        return [PyRunner(command=_HOOK + '_edem()', iterPeriod=1, label='rollingRunner')]

    # -- moisture cohesion (issue 6): liquid-bridge-like attraction, additive, off by default ---------
    def _cohesion_engines(self):
        """[] when cohesion_bond is 0 (the default: no engine, no cost); else the cohesion PyRunner.

        Model (a capillary-like pull, per member-sphere contact, seed-seed and seed-wall alike):
        while two bodies touch, an attractive force F0 = cohesion_bond x m_seed x g acts along the contact
        normal; after they separate the bridge holds on and its pull falls linearly with the gap s,
        F = F0 (1 - s / cohesion_rupture), until s = cohesion_rupture, where it breaks for good (it forms
        again only at a new contact, as YADE's ViscElCapMat bridges do). Stretching a bridge costs
        about F0 x rupture / 2 per separation: the dissipative part (rebounds lose it). Walls are taken as
        the plane of the last contact. Forces are held (O.forces.setPermF on the member spheres) for
        cohesion_period steps. A seed-wall bridge also breaks when its seed is BEHIND_WALL x the rupture gap
        behind the wall's plane without a contact: the wall has left (before 2026-12-24 such a bridge kept its
        full pull for good and spread the lifted pile, docs/VALIDATION.md). F0 / (m g) is the Bond number:
        0.5 means each contact pulls with half the seed weight (YADE_NOTES 1.4: a 1e-11 m3 water bridge between 1 mm spheres pulls with ~4e-4 N,
        1.6 seed weights)."""
        bond = float(self.P.get('cohesion_bond', 0.0) or 0.0)
        if bond <= 0:
            return []
        import __main__
        from yade import PyRunner
        self.coh_bond = bond
        self.coh_rupture = float(self.P.get('cohesion_rupture', 2e-4))
        self.coh_period = int(self.P.get('cohesion_period', 1))
        self._coh_bridges = {}       # (id1, id2) -> [kind, data]: stretched bridges after separation
        self._coh_forced = set()
        self.coh_stats = {'bridges_ruptured': 0}
        __main__.__dict__[_HOOK + '_cohesion'] = self._step_cohesion
        return [PyRunner(command=_HOOK + '_cohesion()', iterPeriod=self.coh_period, label='cohesionRunner')]

    def _step_cohesion(self):
        from yade import O, Vector3
        m = self.m_seed if self.m_seed else 0.0
        F0 = self.coh_bond * m * 9.81
        dr = self.coh_rupture
        info = self._info
        bodies = O.bodies
        forces = {}

        def push(bid, f):
            forces[bid] = forces[bid] + f if bid in forces else f

        live = {}
        seed = self.seed_mat
        for i in O.interactions.all(True):
            i1, i2 = info(i.id1), info(i.id2)
            n = i.geom.normal                       # from body 1 to body 2
            f = n * F0
            if i1[2] >= 0:
                push(i.id1, f)                      # pulled towards body 2
            if i2[2] >= 0:
                push(i.id2, -f)
            if i1[0] == seed and i2[0] == seed:
                live[(i.id1, i.id2)] = ['ss', i1[1] + i2[1]]
            else:                                   # seed-wall: remember the wall plane
                sid, sgn = (i.id2, 1.0) if i2[0] == seed else (i.id1, -1.0)
                nout = n * sgn                      # from the wall to the seed sphere
                x = bodies[sid].state.pos
                r = i2[1] if sgn > 0 else i1[1]
                live[(i.id1, i.id2)] = ['sw', sid, nout, x.dot(nout) - r + i.geom.penetrationDepth, r]
        bridges = {}
        for key, st in list(self._coh_bridges.items()) + [(k, v) for k, v in getattr(self, '_coh_last', {}).items()
                                                          if k not in live]:
            if key in live or key in bridges:
                continue
            if st[0] == 'ss':
                b1, b2 = bodies[key[0]], bodies[key[1]]
                if b1 is None or b2 is None:
                    continue
                d = b2.state.pos - b1.state.pos
                dist = d.norm()
                s = dist - st[1]
                if s >= dr or dist <= 0:
                    self.coh_stats['bridges_ruptured'] += 1
                    continue
                u = d / dist
                f = u * (F0 * max(0.0, 1.0 - max(s, 0.0) / dr))
                if info(key[0])[2] >= 0:
                    push(key[0], f)
                if info(key[1])[2] >= 0:
                    push(key[1], -f)
            else:
                b = bodies[st[1]]
                if b is None:
                    continue
                s = b.state.pos.dot(st[2]) - st[4] - st[3]
                # behind the wall's plane without a contact: the wall has gone (the lifted cylinder, a facet's
                # edge); holding the pull there pushed every seed that had touched the cylinder outwards
                if s >= dr or s < -BEHIND_WALL * dr:
                    self.coh_stats['bridges_ruptured'] += 1
                    continue
                push(st[1], -st[2] * (F0 * max(0.0, 1.0 - max(s, 0.0) / dr)))
            bridges[key] = st
        self._coh_bridges = bridges
        self._coh_last = live
        setF = O.forces.setPermF
        zero = Vector3(0, 0, 0)
        for bid in self._coh_forced.difference(forces):
            setF(bid, zero)
        for bid, f in forces.items():
            setF(bid, f)
        self._coh_forced = set(forces)

    # -- per-contact PyRunners ------------------------------------------------------------------
    # Python costs ~1 us per real contact and call for the set-up check (hertz_mindlin) and ~8 us for the
    # rolling moment (linear); a PyRunner call itself costs ~20 us. See docs/CONTACT_LAWS.md.
    def _step_hm(self):
        from yade import O, Vector3
        info = self._info
        for i in O.interactions.all(True):
            p = i.phys
            if p.ktw == _FLAG:
                continue
            i1, i2 = info(i.id1), info(i.id2)
            pair, R, ss, m0 = self._pair_of(i1, i2)
            sR = math.sqrt(R)
            p.kno = 4.0 / 3.0 * pair.E_star * sR
            p.kso = 8.0 * pair.G_star * sR
            p.tangensOfFrictionAngle = pair.mus
            p.betan, p.betas = pair.betan, pair.betas
            if pair.krot > 0.0:
                p.maxBendPl = pair.mur * (self._lever(i, i1, i2) if self.rolling == 'edem_lever' else R)
                p.kr = pair.krot
            else:                            # no spring: and no moment left from before the set-up
                p.kr, p.maxBendPl = 0.0, 0.0
                p.momentBend = Vector3(0, 0, 0)
            p.ktw = _FLAG
            self.n_setup += 1

    def _lever(self, i, i1, i2):
        """edem_lever's lever arm: the mean distance of the contact point from the centres of mass of the
        contact's dynamic bodies (a wall has none)."""
        from yade import O
        c = i.geom.contactPoint
        arms = [(c - O.bodies[d].state.pos).norm() for d in (i1[2], i2[2]) if d >= 0]
        lever = sum(arms) / len(arms)
        k = 'ss' if len(arms) == 2 else 'sw'
        self.lever_stats[k][0] += 1           # (count, sum): describe() reports the mean lever per pair kind
        self.lever_stats[k][1] += lever
        return lever

    def _step_edem_standard(self):
        """EDEM's standard rolling friction, every step: body i of each contact gets the torque
        -mu_r |Fn| R_i w_i/|w_i| (R_i: contact point to its centre of mass), summed over its contacts as
        S_i w_i/|w_i|. Limiter: S_i is capped so that one step's torque at most stops the body's spin along
        w_i (|w_i| / (dt u.I^-1.u), u = w_i/|w_i|, I the body's inertia), never reverses it."""
        from yade import O
        info, bodies = self._info, O.bodies
        S = {}
        for i in O.interactions.all(True):
            i1, i2 = info(i.id1), info(i.id2)
            pair = self._pair_of(i1, i2)[0]
            if pair.mur <= 0.0:
                continue
            fn = i.phys.normalForce.norm()
            if fn <= 0.0:
                continue
            c = i.geom.contactPoint
            for d in (i1[2], i2[2]):
                if d >= 0:
                    S[d] = S.get(d, 0.0) + pair.mur * fn * (c - bodies[d].state.pos).norm()
        dt = O.dt
        addT = O.forces.addT
        limited = 0
        for d, s in S.items():
            st = bodies[d].state
            w = st.angVel
            wn = w.norm()
            if wn <= 0.0:
                continue
            u = w / wn
            ul = st.ori.conjugate() * u
            I = st.inertia
            s_stop = wn / (dt * (ul[0] ** 2 / I[0] + ul[1] ** 2 / I[1] + ul[2] ** 2 / I[2]))
            if s > s_stop:
                s, limited = s_stop, limited + 1
            addT(d, -u * s)
        self.edem_limited += limited

    def _step_linear(self):
        """Linear law: set up new contacts; then the rolling moment of every contact, an elastic-plastic
        spring on the relative rolling rotation, M -= kr (w_rel - (w_rel.n) n) h, capped at mu_r R |Fn|,
        applied to the two bodies as permanent torques -M / +M (held until the next call)."""
        from yade import O, Vector3
        info = self._info
        bodies = O.bodies
        h = O.dt * self.period if self._t_last is None else O.time - self._t_last
        self._t_last = O.time
        S, newS, torque, wc = self._S, {}, {}, {}
        for i in O.interactions.all(True):
            p = i.phys
            key = (i.id1, i.id2)
            st = S.get(key)
            if st is None or p.mRtype != _LIN_FLAG:
                i1, i2 = info(i.id1), info(i.id2)
                pair, R, ss, m0 = self._pair_of(i1, i2)
                if p.mRtype != _LIN_FLAG:
                    p.kn, p.ks = pair.kn, pair.ks
                    p.cn, p.cs = self._linear_damping(pair, m0)
                    p.tangensOfFrictionAngle = pair.mus
                    p.mR = 0.0
                    p.mRtype = _LIN_FLAG
                    self.n_setup += 1
                # [moment, mu_r R, kr, torque body 1, torque body 2, spin body 1, spin body 2]
                coef = pair.mur * (self._lever(i, i1, i2) if self.rolling == 'edem_lever' else R)
                if self.rolling == 'edem_standard':
                    coef = 0.0               # its torque comes from _step_edem_standard
                st = [Vector3(0, 0, 0), coef, pair.krot, i1[2], i2[2],
                      i1[2] if i1[2] >= 0 else i.id1, i2[2] if i2[2] >= 0 else i.id2]
            newS[key] = st
            coef = st[1]
            if coef <= 0.0:
                continue
            w1 = wc.get(st[5])
            if w1 is None:
                w1 = wc[st[5]] = bodies[st[5]].state.angVel
            w2 = wc.get(st[6])
            if w2 is None:
                w2 = wc[st[6]] = bodies[st[6]].state.angVel
            n = i.geom.normal
            w = w2 - w1
            M = st[0] - (w - n * w.dot(n)) * (st[2] * h)
            M = M - n * M.dot(n)
            fn = p.Fn + p.Fv            # ViscEl's total normal force before its floor at 0
            cap = coef * fn if fn > 0.0 else 0.0
            mn = M.norm()
            if mn > cap:
                M = M * (cap / mn)
            st[0] = M
            d1, d2 = st[3], st[4]
            if d2 >= 0:
                torque[d2] = torque[d2] + M if d2 in torque else M
            if d1 >= 0:
                torque[d1] = torque[d1] - M if d1 in torque else -M
        self._S = newS
        setT = O.forces.setPermT
        if self._torqued:
            zero = Vector3(0, 0, 0)
            for bid in self._torqued.difference(torque):
                setT(bid, zero)
        for bid, T in torque.items():
            setT(bid, T)
        self._torqued = set(torque)

    # -- time step --------------------------------------------------------------------------------
    V_REF = math.sqrt(2 * 9.81 * 0.5)     # impact speed of paper 2's 500 mm drop: the fastest in this study

    def time_step(self, dt_factor=1.0, v_ref=None):
        """dt = dt_factor x t_ref, t_ref = (shortest contact duration of any seed body) / 30.

        The contact duration is taken per member sphere, at a wall and against an identical seed, with the
        member's effective mass m_eff = 1/(1/m + d^2/I_min) (d: distance of its far surface point from the
        centre of mass; m, I of the clump), so clumps are judged by what is integrated (not by the member
        sphere's own mass, as YADE's PWaveTimeStep does, which is 100-1000x too small for clumps with tiny
        corner spheres). hertz_mindlin: Hertz duration 2.87 (m_eff^2/(R* E*^2 v))^(1/5) at v = v_ref
        (default: the 500 mm drop, 3.13 m/s; slower impacts last longer); linear: pi sqrt(m_eff/k).
        The rolling spring adds pi sqrt(I_min/kr). dt_factor 1 resolves every contact with >= 30 steps;
        the explicit-integration stability limit is ~0.64 of a contact duration, i.e. dt_factor ~ 19."""
        from yade import O, Sphere
        v = self.V_REF if v_ref is None else float(v_ref)
        bodies = {}
        for b in O.bodies:
            if isinstance(b.shape, Sphere) and b.material.id == self.seed_mat:
                key = b.clumpId if b.isClumpMember else b.id
                bodies.setdefault(key, []).append(b)
        if not bodies:
            raise RuntimeError('time_step: no seed spheres yet')
        es_w = max(p.E_star for p in self.walls.values()) if self.law == 'hertz_mindlin' else None
        kn_w = max(max(p.kn, p.ks) for p in self.walls.values()) if self.law == 'linear' else None
        tmin, seen = None, set()
        for bid, mem in bodies.items():
            body = O.bodies[bid]
            m = body.state.mass
            I = min(body.state.inertia)
            x = body.state.pos
            sig = (round(m, 12), round(I, 20), tuple(sorted(round(s.shape.radius, 9) for s in mem)))
            if sig in seen:
                continue
            seen.add(sig)
            for s in mem:
                r = s.shape.radius
                d = (s.state.pos - x).norm() + r if body.isClump else r
                meff = 1.0 / (1.0 / m + d * d / I) if body.isClump else m
                if self.law == 'hertz_mindlin':
                    cands = [(meff, r, es_w), (meff / 2, r / 2, self.ss.E_star)]
                    ts = [2.87 * (mm * mm / (R * E * E * v)) ** 0.2 for mm, R, E in cands]
                else:
                    ts = [math.pi * math.sqrt(meff / kn_w),
                          math.pi * math.sqrt(meff / 2 / max(self.ss.kn, self.ss.ks))]
                if self.kr > 0 and self.rolling != 'edem_standard':    # edem_standard has no spring
                    ts.append(math.pi * math.sqrt(I / self.kr))
                t = min(ts)
                tmin = t if tmin is None else min(tmin, t)
        self.t_contact = tmin
        self.t_ref = tmin / 30.0
        self.v_ref = v
        self.dt_factor = dt_factor
        return dt_factor * self.t_ref

    # -- report -----------------------------------------------------------------------------------
    def _rolling_description(self):
        d = {'model': self.rolling}
        if self.rolling == 'edem_standard':
            d.update(torque='-mu_r |Fn| R_i w_i/|w_i| on each body i of a contact (EDEM standard rolling friction)',
                     lever='R_i = |contact point - centre of mass of body i|, every step', twist=True,
                     spring=None, limiter='per body and step, at most the torque that stops its spin along w_i',
                     bodies_limited=getattr(self, 'edem_limited', 0))
        else:
            d.update(torque='elastic-plastic spring M -= kr dtheta_bend (relative bending rotation), '
                            '|M| <= mu_r R |Fn|', twist=False, spring_N_m_rad=self.kr,
                     lever=('R = mean distance of the contact point from the bodies\' centres of mass (from the '
                            'body at a wall), fixed at the contact\'s set-up' if self.rolling == 'edem_lever' else
                            'R = r1 r2/(r1 + r2) seed-seed, r seed-wall (member spheres)'),
                     new_contact='no rolling moment until the per-contact set-up (Ip2 krot = 0)')
            if self.rolling == 'edem_lever':
                d['mean_lever_m'] = {k: (v[1] / v[0] if v[0] else None) for k, v in self.lever_stats.items()}
                d['levers_set'] = {k: v[0] for k, v in self.lever_stats.items()}
        return d

    def describe(self):
        pairs = {}
        for p in [self.ss] + list(self.walls.values()):
            d = p.as_dict()
            if self.law == 'linear' and self.m_seed:
                m0 = self._m0(p is self.ss)
                cn, cs = self._linear_damping(p, m0)
                d.update(cn_nominal_N_s_m=cn, cs_nominal_N_s_m=cs, m0_nominal_kg=m0,
                         zeta_n=cn / (2 * math.sqrt(p.kn * m0)),
                         e_single_sphere=linear_restitution(cn / (2 * math.sqrt(p.kn * m0))))
            pairs[p.name] = d
        out = {
            'law': self.law,
            'yade': ('FrictMat + Ip2_FrictMat_FrictMat_MindlinPhys(betan, betas, frictAngle MatchMakers, krot) '
                     '+ Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True)' if self.law == 'hertz_mindlin' else
                     'ViscElMat + Ip2_ViscElMat_ViscElMat_ViscElPhys + Law2_ScGeom_ViscElPhys_Basic (mR = 0) '
                     '+ rolling spring of rolling_model (PyRunner, permanent torques)'),
            'restitution_basis': self.basis,
            'modulus_scale': self.scale,
            'seed': {'density_kg_m3': self.rho, 'poisson': self.nu_s, 'shear_modulus_Pa': self.G_s,
                     'young_Pa': self.E_s, 'mass_kg': self.m_seed},
            'pairs': pairs,
            'krot_N_m_rad': self.kr,
            'rolling_model': self._rolling_description(),
            'mass_basis': self.mass_basis,
            'hertz_radius': 'seed-seed r1 r2/(r1 + r2), seed-wall r (hertzian=True Ig2)',
            'newton_damping': 0.0,
            'damping_mass': 'clump mass (members state.mass = clump mass)',
            'pair_fix_period': self.period,
            'contacts_set_up': self.n_setup,
            'calibration': None if self.calib is None else dict(
                {k: self.calib.get(k) for k in ('template', 'signature', 'n_orientations', 'made_with', 'date')},
                used=getattr(self, 'calib_note', None)),
            'warnings': list(self.warnings),
            'cohesion': None if not getattr(self, 'coh_bond', 0) else {
                'bond': self.coh_bond, 'force_per_contact_N': self.coh_bond * (self.m_seed or 0.0) * 9.81,
                'rupture_m': self.coh_rupture, 'period': self.coh_period,
                'model': 'constant pull at contact, linear decay to 0 at the rupture gap (PyRunner, setPermF)',
                'bridges_ruptured': self.coh_stats['bridges_ruptured']},
        }
        if getattr(self, 't_ref', None):
            out['time_step'] = {'t_ref_s': self.t_ref, 'dt_factor': self.dt_factor, 'dt_s': self.t_ref * self.dt_factor,
                                'shortest_contact_s': self.t_contact, 'v_ref_m_s': self.v_ref,
                                'basis': 'shortest contact duration of a seed member (effective mass of the '
                                         'body, stiffest pair, Hertz at v_ref) / 30'}
        if self.law == 'linear':
            out['linear_input'] = self.P.get('linear_input', 'stiffness_e')
        return out


def build(P, template=None, reuse_materials=False):
    """Create the materials of P's contact law and return the ContactLaw. ``template``: a loaded
    template dict, 'sphere' (single-sphere bodies: no clump calibration), or None to read P['template'].
    ``reuse_materials=True`` after O.load: take the saved materials (labels 'seed' and the wall names)
    instead of appending new ones; then C.rebind() (keeping the loaded engines) or O.engines = C.engines()."""
    return ContactLaw(P, template, reuse_materials)
