"""The two papers' published tables, transcribed by hand (the project never reads files outside the repo).

Paper 1: "Construction of a discrete element model of buckwheat seeds and calibration of parameters"
         (INMATEH; text copy /work/shared/seeds/000_fd1e9d61e2e5237e.txt at transcription time).
         Tables 1-6, equation (1), the physical repose-angle trials, the validation runs and the optimum.
Paper 2: "Design and performance analysis of a seed metering device for a buckwheat seeder adopting
         discrete element analysis" (text copy /work/shared/seeds/001_3543a90194909497.txt).
         Tables 1-9, the target rate 3.79 g/s at 47.85 r/min, R > 0.99 for the single-factor line.

Conventions
-----------
* Values are transcribed in the units the paper prints (e.g. MPa, mm, r/min, %), *not* SI: this module is
  a transcription. The factor files in ``designs/`` carry the SI values used by the code.
* Published *results* (effects, sums of squares, F, p, K/k/R, relative errors) are kept as the printed
  strings, so that the printed precision ("4.10", "0.042") survives; use :func:`num` and :func:`decimals`.
  Inputs (design matrices, measured responses) are plain numbers.
* Nothing here is corrected. Where a printed value does not follow from the printed data this is found by
  the tests (tests/test_paperdata.py) and listed in :data:`TRANSCRIPTION_NOTES` only when it is an issue of
  the text copy itself (garbled cells), not of the arithmetic.
"""

PAPER1 = ("Construction of a discrete element model of buckwheat seeds and calibration of parameters "
          "(source text: /work/shared/seeds/000_fd1e9d61e2e5237e.txt)")
PAPER2 = ("Design and performance analysis of a seed metering device for a buckwheat seeder adopting "
          "discrete element analysis (source text: /work/shared/seeds/001_3543a90194909497.txt)")


def num(printed):
    """The number a printed cell stands for ("< 0.0001" -> 0.0001, "/" or None -> None)."""
    if printed is None:
        return None
    s = str(printed).replace("<", "").replace(">", "").strip()
    if s in ("", "/"):
        return None
    return float(s)


def decimals(printed):
    """Number of decimals a printed cell carries ("4.10" -> 2, "0.042" -> 3, "84" -> 0)."""
    s = str(printed).replace("<", "").replace(">", "").strip()
    return len(s.split(".")[1]) if "." in s else 0


def matches_printed(value, printed, slack=1e-9):
    """Does ``value`` round to the printed cell? (|value - printed| <= half a unit of its last decimal;
    "< 0.0001" means value < 0.0001). Ties at exactly half a unit count as a match."""
    s = str(printed).strip()
    if s.startswith("<"):
        return value < num(s)
    half = 0.5 * 10.0 ** (-decimals(s))
    return abs(value - num(s)) <= half * (1 + 1e-6) + slack


# --------------------------------------------------------------------------------------------------------
# Paper 1
# --------------------------------------------------------------------------------------------------------

#: Physical repose-angle test (bottomless cone lifting, stainless-steel plate), five trials, degrees.
#: Paper: "The results for the five tests were 25.600°, 25.725°, 24.800°, 24.650° and 25.475°.
#: The final result was the average ... 25.25°, and the standard deviation was 0.49°."
PHYSICAL_REPOSE_TRIALS_DEG = (25.600, 25.725, 24.800, 24.650, 25.475)
PHYSICAL_REPOSE_MEAN_DEG = "25.25"
PHYSICAL_REPOSE_SD_DEG = "0.49"

#: Simulated validation with the calibrated parameters (three runs, degrees), printed mean and error.
VALIDATION_REPOSE_DEG = (24.97, 25.67, 25.53)
VALIDATION_MEAN_DEG = "25.39"
VALIDATION_ERROR_PCT = "0.55"

#: Optimum of the Box-Behnken model (paper 1, "Analysis and optimization of model variance").
OPTIMUM = {"D": 0.510, "H": 0.053, "F": 0.492}

#: Stainless-steel parameters quoted from the literature (paper 1, "Simulation parameters").
STEEL = {"poisson": 0.29, "shear_modulus_MPa": 70000.0, "density_kg_m3": 8000.0}

#: Seed shape (paper 1): heights of the two triangular pyramids and side of the joint triangle, mm.
SEED_SHAPE_MM = {"h1": 4.22, "h2": 1.31, "L1": 5.50}
#: Filling sphere radius in the EDEM particle factory (mm), doubled afterwards; moisture content (%).
FILL_SPHERE_RADIUS_MM = 0.3
MOISTURE_PCT = 12.57
#: Cone used in the repose test (mm): small opening, big opening, height; baseplate side; lift speed m/s.
CONE_MM = {"small_diameter": 30.0, "big_diameter": 80.0, "height": 120.0, "baseplate": 300.0}
CONE_LIFT_SPEED_M_S = 0.02

#: Table 1 - Plackett-Burman factors and levels, as printed (B in MPa). (symbol, name, low, high, unit)
TABLE1_PB_FACTORS = (
    ("A", "Poisson's ratio of buckwheat", 0.3, 0.45, "-"),
    ("B", "Shear modulus of buckwheat", 300.0, 450.0, "MPa"),
    ("C", "Buckwheat-buckwheat restitution coefficient", 0.48, 0.72, "-"),
    ("D", "Buckwheat-buckwheat static friction coefficient", 0.24, 0.36, "-"),
    ("E", "Buckwheat-buckwheat rolling friction coefficient", 0.008, 0.012, "-"),
    ("F", "Buckwheat-stainless steel restitution coefficient", 0.4, 0.6, "-"),
    ("G", "Buckwheat-stainless steel static friction coefficient", 0.448, 0.672, "-"),
    ("H", "Buckwheat-stainless steel rolling friction coefficient", 0.016, 0.024, "-"),
    ("J", "Virtual variable J", -1.0, 1.0, "-"),
    ("K", "Virtual variable K", -1.0, 1.0, "-"),
    ("L", "Virtual variable L", -1.0, 1.0, "-"),
)

#: Table 2 - Plackett-Burman design (coded, columns A B C D E F G H J K L) in the paper's run order.
TABLE2_COLUMNS = ("A", "B", "C", "D", "E", "F", "G", "H", "J", "K", "L")
TABLE2_PB_DESIGN = (
    (-1, 1, 1, -1, 1, 1, 1, -1, -1, -1, 1),
    (-1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1),
    (1, 1, -1, -1, -1, 1, -1, 1, 1, -1, 1),
    (1, 1, 1, -1, -1, -1, 1, -1, 1, 1, -1),
    (-1, -1, 1, -1, 1, 1, -1, 1, 1, 1, -1),
    (1, -1, -1, -1, 1, -1, 1, 1, -1, 1, 1),
    (-1, -1, -1, 1, -1, 1, 1, -1, 1, 1, 1),
    (1, 1, -1, 1, 1, 1, -1, -1, -1, 1, -1),
    (1, -1, 1, 1, 1, -1, -1, -1, 1, -1, 1),
    (1, -1, 1, 1, -1, 1, 1, 1, -1, -1, -1),
    (-1, 1, 1, 1, -1, -1, -1, 1, -1, 1, 1),
    (-1, 1, -1, 1, 1, -1, 1, 1, 1, -1, -1),
)
#: Table 2 - repose angle (degrees), runs 1-12.
TABLE2_REPOSE_DEG = (18.49, 18.87, 19.27, 19.32, 19.53, 21.33, 22.24, 22.38, 22.82, 23.50, 23.81, 24.31)

#: Table 3 - ANOVA of the Plackett-Burman test (Design-Expert 10.0.4), printed strings.
#: Columns: effect, sum of squares, contribution %, F, p. "/" in the paper -> None.
TABLE3_ANOVA = {
    "Model": {"effect": None, "ss": "49.31", "contribution_pct": None, "F": "84.79", "p": "0.0019"},
    "A": {"effect": "0.23", "ss": "0.16", "contribution_pct": "0.32", "F": "2.15", "p": "0.2387"},
    "B": {"effect": "-0.12", "ss": "0.042", "contribution_pct": "0.085", "F": "0.58", "p": "0.5024"},
    "C": {"effect": "-0.15", "ss": "0.072", "contribution_pct": "0.15", "F": "0.99", "p": "0.3928"},
    "D": {"effect": "3.71", "ss": "41.26", "contribution_pct": "83.29", "F": "567.49", "p": "0.0002"},
    "E": {"effect": "0.31", "ss": "0.29", "contribution_pct": "0.58", "F": "3.92", "p": "0.1420"},
    "F": {"effect": "-0.84", "ss": "2.13", "contribution_pct": "4.29", "F": "29.23", "p": "0.0124"},
    "G": {"effect": "0.42", "ss": "0.53", "contribution_pct": "1.06", "F": "7.22", "p": "0.0746"},
    "H": {"effect": "1.27", "ss": "4.85", "contribution_pct": "9.79", "F": "66.73", "p": "0.0038"},
}
#: Paper 1: "D, H and F had significant effects on the repose angle (P<0.05)".
SIGNIFICANT_FACTORS = ("D", "H", "F")

#: Table 4 - steepest-climbing test: (D, H, F, repose angle deg, relative error % as printed).
TABLE4_STEEPEST = (
    (0.24, 0.016, 0.40, 20.49, "18.85"),
    (0.36, 0.032, 0.45, 22.01, "12.83"),
    (0.48, 0.048, 0.50, 25.40, "0.59"),
    (0.60, 0.064, 0.55, 26.52, "5.00"),
)
#: Paper 1: "the optimal interval of D was 0.36-0.60, 0.032-0.064 for H and 0.45-0.55 for F"
#: (the levels of runs 2, 3, 4 become the Box-Behnken low, centre and high levels).
STEEPEST_INTERVAL = {"D": (0.36, 0.60), "H": (0.032, 0.064), "F": (0.45, 0.55)}

#: Table 5 - Box-Behnken test in the paper's run order: (D, H, F, repose angle deg, relative error % printed).
TABLE5_BBD = (
    (0.48, 0.032, 0.55, 24.49, "3.01"),
    (0.60, 0.048, 0.45, 25.11, "0.55"),
    (0.48, 0.064, 0.45, 24.25, "3.96"),
    (0.48, 0.048, 0.50, 24.95, "1.19"),
    (0.36, 0.048, 0.55, 23.28, "7.80"),
    (0.48, 0.032, 0.45, 24.04, "4.79"),
    (0.48, 0.048, 0.50, 25.07, "0.71"),
    (0.36, 0.064, 0.50, 23.65, "6.34"),
    (0.36, 0.048, 0.45, 23.46, "7.09"),
    (0.48, 0.048, 0.50, 25.35, "0.40"),
    (0.60, 0.032, 0.50, 24.67, "2.30"),
    (0.60, 0.064, 0.50, 25.38, "0.51"),
    (0.36, 0.032, 0.50, 23.10, "8.51"),
    (0.60, 0.048, 0.55, 25.19, "0.24"),
    (0.48, 0.064, 0.55, 24.74, "2.02"),
)

#: Equation (1), relative error phi (%) in actual factors:
#: phi = 302.95 - 218.92D - 902.19H - 886.67F + 62.50DH + 102.50DF + 1162.50HF + 143.17D^2
#:       + 2799.48H^2 + 784.67F^2
EQUATION1_TERMS = ("1", "D", "H", "F", "DH", "DF", "HF", "D2", "H2", "F2")
EQUATION1 = {"1": "302.95", "D": "-218.92", "H": "-902.19", "F": "-886.67", "DH": "62.50", "DF": "102.50",
             "HF": "1162.50", "D2": "143.17", "H2": "2799.48", "F2": "784.67"}

#: Table 6 - ANOVA of the Box-Behnken regression: sum of squares, df (not printed; None), mean square, F, p.
TABLE6_ANOVA = {
    "Model": {"ss": "120.09", "ms": "13.34", "F": "117.10", "p": "< 0.0001"},
    "D": {"ss": "85.41", "ms": "85.41", "F": "749.60", "p": "< 0.0001"},
    "H": {"ss": "1.01", "ms": "1.01", "F": "8.85", "p": "0.0310"},
    "F": {"ss": "0.18", "ms": "0.18", "F": "1.58", "p": "0.2643"},
    "DH": {"ss": "0.058", "ms": "0.058", "F": "0.51", "p": "0.5089"},
    "DF": {"ss": "1.51", "ms": "1.51", "F": "13.28", "p": "0.0148"},
    "HF": {"ss": "3.46", "ms": "3.46", "F": "30.36", "p": "0.0027"},
    "D2": {"ss": "15.69", "ms": "15.69", "F": "137.74", "p": "< 0.0001"},
    "H2": {"ss": "1.90", "ms": "1.90", "F": "16.64", "p": "0.0095"},
    "F2": {"ss": "14.21", "ms": "14.21", "F": "124.70", "p": "0.0001"},
    "Residual": {"ss": "0.57", "ms": "0.11", "F": None, "p": None},
    "Lack of Fit": {"ss": "0.25", "ms": "0.084", "F": "0.53", "p": "0.7043"},
    "Pure Error": {"ss": "0.32", "ms": "0.16", "F": None, "p": None},
    "Cor Total": {"ss": "120.66", "ms": None, "F": None, "p": None},
}
TABLE6_R2 = "0.9953"
TABLE6_ADJ_R2 = "0.9868"

#: NOT PRINTED IN THE PAPER - a finding of this package (see tests/test_paperdata.py and
#: ``python -m seeddem.papers.study bbd``): Table 6 and equation (1) do not follow from Table 5 as printed,
#: but they do, to printed precision, if the responses (angle and relative error together) of seven runs
#: are reassigned among runs with the same D level: y_analysed[i] = y_printed[TABLE5_REASSIGNMENT[i]]
#: (0-based), i.e. runs 3<->15 and 9<->13 swapped, and runs 11, 12, 14 take the values printed for
#: runs 12, 14, 11. Found by exhaustive search over the 24^3 within-D-level reassignments
#: (seeddem.stats.find_response_reassignments); it is the only one of the 13 824 that also gives eq. (1).
TABLE5_REASSIGNMENT = (0, 1, 14, 3, 4, 5, 6, 7, 12, 9, 11, 13, 8, 10, 2)

# --------------------------------------------------------------------------------------------------------
# Paper 2
# --------------------------------------------------------------------------------------------------------

#: Table 1 - size parameters (50 seeds): length, width, height, equivalent diameter (mm), sphericity (%).
P2_TABLE1_SIZE = {"length_mm": 6.35, "width_mm": 4.12, "height_mm": 3.90, "equivalent_diameter_mm": 4.67,
                  "sphericity_pct": 74.0}
#: Density (g/mL, 10 repeats) and water content (%, 5 repeats).
P2_DENSITY_G_ML = 1.083
P2_WATER_CONTENT_PCT = 12.4
#: Table 2 - dynamic/static friction coefficients (mu_k, mu_s) on materials.
P2_TABLE2_FRICTION = {"plastic plate": (0.35, 0.42), "plexiglass": (0.58, 0.73),
                      "aluminum plate": (0.31, 0.35), "seed brush": (0.42, 0.57)}
#: Table 3 - coefficients of restitution (drop from 500 mm).
P2_TABLE3_RESTITUTION = {"buckwheat seed pile": 0.22, "aluminum plate": 0.46, "plexiglass": 0.51,
                         "seed brush": 0.22}
#: Table 4 - elastic modulus E (MPa) and normal stiffness k_n1 (N/mm) along length, width, height.
P2_TABLE4_ELASTIC = {"E_MPa": (96.4, 115.3, 127.5), "kn1_N_mm": (30.2, 61.3, 74.91)}
#: Table 5 - stiffness coefficients (N/mm), length/width/height direction.
P2_TABLE5_STIFFNESS = {"kn_seed_seed": (15.1, 30.7, 37.5), "kn_seed_wall": (30.2, 61.3, 74.9),
                       "ks_seed_seed": (12.1, 24.5, 30.0), "ks_seed_wall": (24.2, 49.0, 59.9)}
#: Table 6 - damping coefficients (N/(m/s)), length/width/height direction.
P2_TABLE6_DAMPING = {"cn_seed_seed": (0.47, 0.68, 0.75), "cn_seed_wall": (0.67, 0.96, 1.06),
                     "cs_seed_seed": (0.42, 0.60, 0.67), "cs_seed_wall": (0.60, 0.85, 0.94)}
#: Preliminary metering-wheel design (mm, count): diameter, working length, groove radius, groove number.
P2_WHEEL = {"d_w_mm": 60.0, "L_w_mm": 20.0, "r_w_mm": 3.0, "z_w": 20}

#: Table 7 - factors and levels of the orthogonal test: (symbol, name, level 1, level 2, unit).
P2_TABLE7_FACTORS = (
    ("A", "Rotational speed", 24.25, 55.67, "r/min"),
    ("B", "Groove radius", 2.0, 3.0, "mm"),
    ("C", "Groove number", 16, 20, "-"),
)
#: Table 8 - L4(2^3) scheme (levels of A, B, C) and seeding rate (g/s), runs 1-4.
P2_TABLE8_LEVELS = ((1, 1, 1), (1, 2, 2), (2, 1, 2), (2, 2, 1))
P2_TABLE8_RATE_G_S = (0.40, 1.95, 0.74, 3.36)
#: Table 8 - printed range analysis (columns A, B, C).
P2_TABLE8_PRINTED = {
    "K1": ("2.35", "1.14", "3.76"),
    "K2": ("4.10", "5.31", "2.69"),
    "k1": ("1.18", "0.57", "1.88"),
    "k2": ("2.05", "2.66", "1.35"),
    "R": ("0.87", "2.09", "0.53"),
}
P2_TABLE8_ORDER = ("B", "A", "C")          # "B > A > C"
P2_TABLE8_OPTIMUM = {"B": 2, "A": 2, "C": 1}  # "B2A2C1"

#: Table 9 - supplementary test at groove radius 3 mm: speeds (r/min) and rates (g/s) for 16 and 20 grooves.
P2_TABLE9_SPEED_RPM = (24.25, 38.17, 55.67)
P2_TABLE9_RATE_G_S = {16: (1.63, 2.27, 3.39), 20: (2.02, 2.82, 4.41)}
#: Final optimum B2A2C2 (r = 3 mm, 55.67 r/min, 20 grooves) after the supplementary test.
P2_FINAL_OPTIMUM = {"wheel_speed_rpm": 55.67, "groove_radius_mm": 3.0, "groove_count": 20}

#: Single-factor speed test (Fig. 10; data points only in the figure, not in the text):
#: "the correlation coefficient R of linear fitting is greater than 0.99. The metering rate ... reaches
#: the target value of 3.79 g/s at a rotational speed of 47.85 r/min."
P2_TARGET_RATE_G_S = 3.79
P2_TARGET_SPEED_RPM = 47.85
P2_FIG10_MIN_R = 0.99

#: Problems of the text copy itself (not of the paper's arithmetic).
TRANSCRIPTION_NOTES = (
    "Paper 2 Table 8: the 'Target seeding rate (g/s)' column is garbled in the text copy ('2 70', '5.19'); "
    "the text states the target as 3.79 g/s and that value is used.",
    "Paper 2 Fig. 10: the single-factor speed data are only plotted; only R > 0.99 and 3.79 g/s at "
    "47.85 r/min are given in the text.",
    "Paper 1 Table 6: degrees of freedom are not printed.",
)
