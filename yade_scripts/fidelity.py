"""Fidelity tiers: the one place that says what `smoke`, `quick` and `paper` change, per scene.

smoke     : seconds, for tests (few seeds, coarse clumps, soft contacts, short runs);
quick     : minutes, for the demo;
full_cone : paper 1's own test, the cone filled to the brim and lifted at 0.02 m/s, with the cheapest seed
            model and stiffness (an hour or two; checkpointed, it resumes across sessions);
paper     : the papers' full geometry and seed model (days).
Values here override a scene's defaults; explicitly given parameters override the tier.
The benchmark (`make bench`) reports how far each tier's answer is from `paper`.
"""

TIERS = ('smoke', 'quick', 'full_cone', 'paper')

_VALUES = {
    # what each tier of the cone lift changes: seed count (fill height), clump template, stiffness
    # softening, lift speed. Justified by the fidelity benchmark (BENCHMARKS.md).
    # pair_fix_period: the per-contact PyRunner (contact_laws.py) every 10 (smoke) or 30 (quick, paper) steps
    # instead of every step. A contact's first steps keep YADE's own Hertz-Mindlin values, which the
    # material set-up makes exact except the rolling cap (docs/CONTACT_LAWS.md). Every step it was 1/3 of a
    # smoke lift's cost (54 -> 35 s at 10); 10 -> 30 takes the PyRunner from 8.7 to 3.7 % of a smoke lift's
    # wall time and moved the smoke angle by +0.74 deg over 4 fills each, 0.7 standard errors (BENCHMARKS.md,
    # "Per-contact PyRunner period"). Smoke keeps 10: the smoke studies and their results stay comparable.
    'cylinder_lift': {
        'smoke': {'n_seeds': 250, 'template': 'geometry/templates/paper1_fit4.json',
                  'modulus_scale': 0.001, 'dt_factor': 3.0, 'lift_speed': 0.05, 'pair_fix_period': 10},
        'quick': {'n_seeds': 1000, 'template': 'geometry/templates/paper1_fit4.json',
                  'modulus_scale': 0.01, 'dt_factor': 3.0, 'lift_speed': 0.05, 'pair_fix_period': 30},
        # full_cone: 8000 seeds poured (the loose lattice stands in a temporary cylinder above the brim),
        # settled, struck off at the brim (about 7 500 stay: paper 1's "about 7 000"), lifted at paper 1's
        # 0.02 m/s. Seed model and stiffness from the quick side-by-sides, 6 paired fills each
        # (docs/VALIDATION.md, "The full-cone tier"): fit4 reads 2.69 +- 0.63 deg below fit8 and modulus
        # x 0.001 1.51 +- 0.35 deg below x 0.01, both beyond one fill's scatter (~0.8 deg), so the cheaper
        # shortcuts are refused, and so is dt_factor 5 (-1.15 +- 0.60 deg). The rest ends on the pile
        # (rest_basis 'pile'): over 29 quick piles it reads -0.07 +- 0.04 deg from the every-seed criterion.
        # A checkpoint every 0.2 s of simulated time (10-20 min of wall time at 1 thread): a run outlives
        # a session.
        'full_cone': {'n_seeds': 8000, 'template': 'geometry/templates/paper1_fit8.json',
                      'modulus_scale': 0.01, 'dt_factor': 3.0, 'lift_speed': 0.02, 'pair_fix_period': 30,
                      'rest_basis': 'pile', 'checkpoint_every_sim_s': 0.2, 'fill_max_time': 3.0},
        'paper': {'n_seeds': 8000, 'template': 'geometry/templates/paper1_paper.json',
                  'modulus_scale': 0.1, 'lift_speed': 0.02, 'pair_fix_period': 30},
    },
    # the fluted-wheel seed meter of paper 2 (fluted_wheel.py): box load, clump template, stiffness softening
    # of paper 2's linear springs (kn x modulus_scale, cn x sqrt(modulus_scale): the damping ratio is kept),
    # start-up and measuring window in wheel revolutions. BENCHMARKS.md, "Fluted-wheel metering".
    # n_seeds 700 floods the wheel at every tier: the bed's top stays >= 3 seed layers (14 mm) over the crown
    # (measured: bed_layers_min in every result). pair_fix_period 100: without rolling friction (paper 2 has
    # none) the per-contact set-up only rewrites what the materials already give a new contact (identical
    # seeds: the series rule is exact for every pair, docs/CONTACT_LAWS.md), so it runs rarely; a run with
    # rolling friction needs it every 10 steps (the old default).
    'fluted_wheel': {
        # groove arcs of 12 facets (0.8 mm wide at r_w 3 mm): a seed member touches fewer facets at once, whose
        # dashpots (Table 6) add up and limit the stable time step; dt_factor 4 with 24 facets blew up
        'smoke': {'n_seeds': 700, 'template': 'geometry/templates/paper2_fit4.json', 'modulus_scale': 0.001,
                  'dt_factor': 3.0, 'groove_segments': 12, 'startup_revs': 0.25, 'measure_revs': 0.4,
                  'fill_min_time': 0.1, 'fill_max_time': 0.5, 'fill_rest_speed': 0.1, 'pair_fix_period': 100},
        # quick: 2 revolutions measured (40 groove passages): over 1 the count noise of 4-6 seeds per groove
        # left each rate +-9 % uncertain and the 7-speed line at R = 0.96 (BENCHMARKS.md)
        'quick': {'n_seeds': 700, 'template': 'geometry/templates/paper2_fit4.json', 'modulus_scale': 0.003,
                  'dt_factor': 3.0, 'groove_segments': 12, 'startup_revs': 0.3, 'measure_revs': 2.0,
                  'fill_max_time': 0.4, 'pair_fix_period': 100},
        'paper': {'n_seeds': 1000, 'template': 'geometry/templates/paper2_paper.json', 'modulus_scale': 1.0,
                  'dt_factor': 2.0, 'startup_revs': 0.5, 'measure_revs': 3.0, 'pair_fix_period': 1},
    },
    'drop_pile': {
        'smoke': {'template': 'geometry/templates/paper1_fit4.json', 'modulus_scale': 0.001},
        'quick': {'template': 'geometry/templates/paper1_fit8.json', 'modulus_scale': 0.03},
        'paper': {'template': 'geometry/templates/paper1_paper.json', 'modulus_scale': 1.0},
    },
    # single-seed contact-law tests (tests/test_contact_laws_yade.py runs smoke)
    'single_drop': {
        'smoke': {'template': 'geometry/templates/paper1_fit4.json', 'modulus_scale': 0.01, 'n_orientations': 32},
        'quick': {'template': 'geometry/templates/paper1_fit8.json', 'modulus_scale': 0.01, 'n_orientations': 128},
        'paper': {'template': 'geometry/templates/paper1_paper.json', 'modulus_scale': 1.0, 'n_orientations': 256},
    },
    'single_incline': {   # fit4 is a ball with tiny corner spheres: it rolls instead of sliding
        'smoke': {'template': 'geometry/templates/paper1_fit8.json', 'modulus_scale': 0.001},
        'quick': {'template': 'geometry/templates/paper1_fit8.json', 'modulus_scale': 0.01},
        'paper': {'template': 'geometry/templates/paper1_paper.json', 'modulus_scale': 1.0},
    },
    'single_roll': {
        'smoke': {'template': 'geometry/templates/paper1_fit4.json', 'modulus_scale': 0.01},
        'quick': {'template': 'geometry/templates/paper1_fit8.json', 'modulus_scale': 0.01},
        'paper': {'template': 'geometry/templates/paper1_paper.json', 'modulus_scale': 1.0},
    },
}


def tier_values(scene, tier):
    return dict(_VALUES.get(scene, {}).get(tier, {}))
