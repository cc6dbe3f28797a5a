"""Designs of experiments (coded and actual) and the run tables that ``yade-batch`` executes.

Coded units: -1 at a factor's low level, +1 at its high level (``Factor.to_coded`` / ``to_actual``).

* :func:`plackett_burman` - cyclic Plackett-Burman (1946) designs from the standard generator rows; the
  12-run design from ``++-+++---+-`` is, as a set of runs, exactly paper 1's Table 2 (Design-Expert
  lists the same 12 runs in another order).
* :func:`steepest_ascent_path` (from coefficients / effects) and :func:`steepest_by_hand` (start + k*step,
  as paper 1's Table 4).
* :func:`box_behnken`, :func:`orthogonal_l4`, :func:`full_factorial`, :func:`sweep` (pyDOE2 where it has it).
* :func:`build_design` - the design a factor file asks for; :func:`write_run_table` /
  :func:`read_run_table` - the yade-batch table (+ CSV).
"""
import ast
import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyDOE2

from seeddem.errors import InputError
from seeddem.io import atomic_write_text

#: Plackett & Burman (1946) generator rows; the design is the N-1 cyclic shifts plus a row of all minus.
PB_GENERATORS = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}


def pb_generator(n_runs):
    """The standard generator row for ``n_runs`` runs as a +-1 integer array."""
    if n_runs not in PB_GENERATORS:
        raise InputError("n_runs", f"must be one of {sorted(PB_GENERATORS)}, got {n_runs!r}")
    return np.array([1 if c == "+" else -1 for c in PB_GENERATORS[n_runs]], dtype=int)


def plackett_burman(n_columns, n_runs=None):
    """Cyclic Plackett-Burman design, shape (n_runs, n_columns), entries +-1.

    Row i (i = 0..N-2) is the generator shifted right by i; the last row is all -1. ``n_runs`` defaults to
    the smallest tabulated N > n_columns. Use the spare columns as dummies (error estimate).
    """
    if isinstance(n_columns, bool) or not isinstance(n_columns, (int, np.integer)) or n_columns < 1:
        raise InputError("n_columns", f"must be an integer in [1, 23], got {n_columns!r}")
    if n_runs is None:
        fits = [n for n in sorted(PB_GENERATORS) if n > n_columns]
        if not fits:
            raise InputError("n_columns", f"must be an integer in [1, 23], got {n_columns!r}")
        n_runs = fits[0]
    gen = pb_generator(n_runs)
    if n_columns > n_runs - 1:
        raise InputError("n_columns", f"must be an integer in [1, {n_runs - 1}] for {n_runs} runs, got {n_columns}")
    rows = [np.roll(gen, i) for i in range(n_runs - 1)] + [-np.ones(n_runs - 1, dtype=int)]
    return np.array(rows, dtype=int)[:, :n_columns]


#: half-width (coded units) of the starting design of an adaptive calibration: inside the box, so that the
#: surrogate's first linear trend is measured where the target is most likely, not on the box faces
INITIAL_SPREAD = 0.5


def initial_design(n_factors, spread=INITIAL_SPREAD):
    """Smallest two-level resolution-III start for ``n_factors`` (main effects estimable), at +-spread coded:
    2 runs (1 factor), the 2^2 factorial (2), the 2^(3-1) half fraction with C = AB (3: 4 runs), else a
    Plackett-Burman design."""
    if n_factors == 1:
        base = np.array([[-1.0], [1.0]])
    elif n_factors == 2:
        base = pyDOE2.ff2n(2)
    elif n_factors == 3:
        base = pyDOE2.fracfact("a b ab")
    else:
        base = plackett_burman(n_factors).astype(float)
    return spread * np.asarray(base, float)


def same_runs(design_a, design_b, decimals=9):
    """True if two designs contain the same runs (as multisets), whatever their order."""
    a, b = np.round(np.asarray(design_a, float), decimals), np.round(np.asarray(design_b, float), decimals)
    if a.shape != b.shape:
        return False
    return sorted(map(tuple, a.tolist())) == sorted(map(tuple, b.tolist()))


def column_sums(coded):
    """Column sums of a coded design (all zero = balanced)."""
    return np.asarray(coded, float).sum(axis=0)


def cross_products(coded):
    """X^T X of a coded design; diagonal = N for a +-1 design, off-diagonal zero = pairwise orthogonal."""
    x = np.asarray(coded, float)
    return x.T @ x


def is_balanced(coded, atol=1e-12):
    return bool(np.all(np.abs(column_sums(coded)) <= atol))


def is_orthogonal(coded, atol=1e-12):
    xtx = cross_products(coded)
    return bool(np.all(np.abs(xtx - np.diag(np.diag(xtx))) <= atol))


def box_behnken(n_factors, center_points=3):
    """Box-Behnken design in coded units (pyDOE2 standard order: edge mid-points, then centre points)."""
    if isinstance(n_factors, bool) or not isinstance(n_factors, (int, np.integer)) or n_factors < 3:
        raise InputError("n_factors", f"must be an integer in [3, inf), got {n_factors!r}")
    if isinstance(center_points, bool) or not isinstance(center_points, (int, np.integer)) or center_points < 1:
        raise InputError("center_points", f"must be an integer in [1, inf), got {center_points!r}")
    return pyDOE2.bbdesign(int(n_factors), center=int(center_points))


#: L4(2^3) orthogonal array, levels 1/2 (Taguchi standard order; paper 2's Table 8 uses it).
L4_LEVELS = np.array([[1, 1, 1], [1, 2, 2], [2, 1, 2], [2, 2, 1]], dtype=int)


def orthogonal_l4():
    """L4(2^3) in levels 1/2 (shape 4x3). Note: its third column is the (negated) AB interaction."""
    return L4_LEVELS.copy()


def full_factorial(level_counts):
    """All combinations of level indices 0..n_i-1 (pyDOE2.fullfact order: first factor fastest)."""
    counts = list(level_counts)
    for i, n in enumerate(counts):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise InputError(f"level_counts[{i}]", f"must be an integer in [2, inf), got {n!r}")
    return pyDOE2.fullfact(counts).astype(int)


def sweep(levels):
    """Single-factor sweep: one run per level, column vector."""
    lv = np.asarray(levels, float).reshape(-1, 1)
    if lv.shape[0] < 2:
        raise InputError("levels", f"must list at least 2 levels, got {lv.ravel().tolist()}")
    return lv


def steepest_by_hand(start, step, n_steps):
    """Points start + k*step, k = 0..n_steps-1 (actual units), shape (n_steps, k) - paper 1's Table 4 way."""
    start, step = np.atleast_1d(np.asarray(start, float)), np.atleast_1d(np.asarray(step, float))
    if start.shape != step.shape:
        raise InputError("step", f"must have one entry per factor ({start.size}), got {step.size}")
    return start[None, :] + np.arange(int(n_steps))[:, None] * step[None, :]


def steepest_ascent_path(coefficients, center, half_range, lead_step, n_steps, lead=None, maximise=True,
                         start=None):
    """Path of steepest ascent (or descent) of a first-order model, actual units.

    ``coefficients`` are the first-order coefficients (or effects - only their ratios matter) in *coded*
    units; the coded move of factor i per step is ``lead_step_coded * b_i / |b_lead|``, where the leading
    factor (largest |b| unless ``lead`` is given) moves ``lead_step`` (actual units, sign ignored) per
    step. The path starts at ``start`` (actual; default: the centre) and has ``n_steps`` points including
    the start. Returns (points (n_steps, k), step_actual (k,)).
    """
    b = np.asarray(coefficients, float)
    center, half = np.asarray(center, float), np.asarray(half_range, float)
    if b.shape != center.shape or b.shape != half.shape:
        raise InputError("coefficients", "coefficients, center and half_range need the same length")
    if not np.any(b):
        raise InputError("coefficients", "all zero: no direction of ascent")
    lead = int(np.argmax(np.abs(b))) if lead is None else int(lead)
    sign = 1.0 if maximise else -1.0
    coded_step = abs(float(lead_step)) / half[lead] * sign * b / abs(b[lead])
    step_actual = coded_step * half
    origin = center if start is None else np.asarray(start, float)
    return steepest_by_hand(origin, step_actual, n_steps), step_actual


# ---------------------------------------------------------------------------------------------- from a spec

@dataclass(frozen=True)
class Design:
    """A design ready to run: run labels, coded and actual matrices (columns = spec.factors order)."""
    labels: tuple
    coded: np.ndarray
    actual: np.ndarray
    symbols: tuple


def _levels_of(f):
    return f.levels if f.levels is not None else (f.low, f.high)


def _actual_from_coded(coded, factors):
    return np.column_stack([f.to_actual(coded[:, j]) for j, f in enumerate(factors)])


def design_matrix(spec):
    """Actual-unit design matrix (runs x factors, spec order) for a :class:`~seeddem.stats.factors.FactorSpec`."""
    factors = spec.factors
    if spec.design == "plackett_burman":
        return _actual_from_coded(plackett_burman(len(factors)).astype(float), factors)
    if spec.design == "box_behnken":
        return _actual_from_coded(box_behnken(len(factors), spec.center_points), factors)
    if spec.design == "orthogonal_l4":
        return _actual_from_coded(2.0 * orthogonal_l4() - 3.0, factors)
    if spec.design == "steepest_ascent":
        return steepest_by_hand([f.start for f in factors], [f.step for f in factors], spec.n_steps)
    if spec.design == "full_factorial":
        lv = [_levels_of(f) for f in factors]
        idx = full_factorial([len(v) for v in lv])
        return np.column_stack([np.asarray(lv[j], float)[idx[:, j]] for j in range(len(factors))])
    if spec.design == "sweep":
        return sweep(factors[0].levels)
    if spec.design == "adaptive":     # the starting runs; the rest are chosen by seeddem.calibration.adaptive
        return _actual_from_coded(initial_design(len(factors)), factors)
    raise InputError("experiment.design", f"unknown design {spec.design!r}")


def run_labels(prefix, n):
    width = max(2, len(str(n)))
    return tuple(f"{prefix}{i:0{width}d}" for i in range(1, n + 1))


def build_design(spec):
    """The :class:`Design` a factor file describes (actual values rounded to 12 significant digits)."""
    actual = np.vectorize(_clean)(design_matrix(spec).astype(float))
    coded = np.column_stack([f.to_coded(actual[:, j]) for j, f in enumerate(spec.factors)])
    coded = np.where(np.abs(coded - np.round(coded)) < 1e-9, np.round(coded), coded)
    return Design(labels=run_labels(spec.label_prefix, actual.shape[0]), coded=coded, actual=actual,
                  symbols=spec.symbols)


# ---------------------------------------------------------------------------------------------- run tables

def _clean(v):
    """Round a float to 12 significant digits (kills 0.30000000000000004 from coded->actual)."""
    return float(f"{float(v):.12g}")


def python_literal(value, field="value"):
    """A value as a blank-free Python literal that yade-batch can eval(): numbers bare, strings quoted."""
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise InputError(field, f"must be a finite number, got {value!r}")
        return repr(_clean(value))
    if isinstance(value, str):
        if not value or any(c.isspace() for c in value) or "#" in value:
            raise InputError(field, f"strings in run tables must be non-empty without blanks or '#', got {value!r}")
        return repr(value)
    raise InputError(field, f"must be a number, bool or string, got {type(value).__name__}")


def _seed_list(seeds, n):
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        return [int(seeds) + i for i in range(n)]
    seeds = list(seeds)
    if len(seeds) != n:
        raise InputError("seeds", f"must be one integer or a list of {n} integers, got {len(seeds)} values")
    for i, s in enumerate(seeds):
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
            raise InputError(f"seeds[{i}]", f"must be an integer, got {s!r}")
    return [int(s) for s in seeds]


def run_rows(design_rows, factor_spec, fixed=None, seeds=0, labels=None):
    """The run table as (columns, rows of Python values): description, seed, factors, fixed parameters.

    ``design_rows``: actual values, one column per factor of ``factor_spec.factors`` (dummies included).
    Dummy columns are *not* scene parameters; they appear only in the CSV (see :func:`write_run_table`).
    ``seeds``: one int (run i gets seeds + i, so replicated centre points get distinct fills) or a list.
    """
    x = np.atleast_2d(np.asarray(design_rows, dtype=float))
    factors = factor_spec.factors
    if x.shape[1] != len(factors):
        raise InputError("design_rows", f"must have {len(factors)} columns ({list(factor_spec.symbols)}), "
                         f"got {x.shape[1]}")
    n = x.shape[0]
    labels = run_labels(factor_spec.label_prefix, n) if labels is None else tuple(labels)
    if len(labels) != n or len(set(labels)) != n:
        raise InputError("labels", f"must be {n} distinct run names, got {list(labels)}")
    for lab in labels:
        python_literal(lab, "labels")  # no blanks
    fixed = dict(factor_spec.fixed if fixed is None else fixed)
    seed_values = _seed_list(seeds, n)
    columns = ["description", "seed"] + [f.column for f in factors] + list(fixed)
    rows = []
    for i in range(n):
        vals = [int(round(v)) if f.kind == "integer" else _clean(v) for f, v in zip(factors, x[i])]
        for f, v in zip(factors, x[i]):
            if f.kind == "integer" and abs(v - round(v)) > 1e-9:
                raise InputError(f"design_rows[{i}].{f.symbol}", f"must be an integer, got {v!r}")
        rows.append([labels[i], seed_values[i]] + vals + list(fixed.values()))
    return columns, rows


def write_run_table(path, design_rows, factor_spec, fixed=None, seeds=0, labels=None, header_comment=None):
    """Write the yade-batch table ``path`` (whitespace separated) and ``path`` with suffix ``.csv``.

    Text table: comment lines (``#``), then the column names, then one line per run. ``description`` is the
    bare run name (yade-batch uses it for log names and does not eval it); every other value is a Python
    literal (numbers bare, strings quoted) because YADE eval()s them. Dummy factors are left out of the text
    table (a scene would reject unknown parameters); the CSV has them, as ``dummy_<symbol>`` = -1/+1.
    Returns (text_path, csv_path).
    """
    path = Path(path)
    columns, rows = run_rows(design_rows, factor_spec, fixed, seeds, labels)
    dummy_cols = {f.column for f in factor_spec.dummies}
    keep = [j for j, c in enumerate(columns) if c not in dummy_cols]
    cells = [[columns[j] for j in keep]]
    for r in rows:
        cells.append([r[0]] + [python_literal(r[j], columns[j]) for j in keep[1:]])
    widths = [max(len(c[j]) for c in cells) for j in range(len(keep))]
    lines = [f"# {line}" for line in (header_comment or _default_comment(factor_spec)).splitlines()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(cell, widths)).rstrip() for cell in cells]
    txt = atomic_write_text(path, "\n".join(lines) + "\n")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([v if isinstance(v, str) else python_literal(v) for v in r])
    csv_path = atomic_write_text(path.with_suffix(".csv"), buf.getvalue())
    return txt, csv_path


def _default_comment(spec):
    src = f" ({spec.source})" if spec.source else ""
    return (f"seeddem run table: experiment {spec.name}, design {spec.design}{src}\n"
            "SI units; description = run name; all other values are Python literals (yade-batch eval()s them)")


def read_run_table(path):
    """Parse a yade-batch text table back -> list of dicts (``description`` as str, the rest literal_eval'd).

    Follows yade's TableParamReader: ``#`` comments, blank lines ignored, first usable line = headings,
    ``=`` repeats the value of the previous line.
    """
    lines = []
    for raw in Path(path).read_text().splitlines():
        s = raw.split("#", 1)[0].strip()
        if s:
            lines.append(s.split())
    if not lines:
        raise InputError("run_table", f"{path}: no column headings")
    head, out, prev = lines[0], [], None
    for n, cells in enumerate(lines[1:], start=1):
        if len(cells) != len(head):
            raise InputError("run_table", f"{path}: data line {n} has {len(cells)} values, headings have {len(head)}")
        row = {}
        for h, c in zip(head, cells):
            if c == "=":
                if prev is None:
                    raise InputError("run_table", f"{path}: '=' on the first data line")
                row[h] = prev[h]
            elif h == "description":
                row[h] = c
            else:
                try:
                    row[h] = ast.literal_eval(c)
                except (ValueError, SyntaxError):
                    raise InputError(f"run_table.{h}", f"{path}: {c!r} is not a Python literal") from None
        out.append(row)
        prev = row
    return out
