"""Factor files (``designs/*.toml``): which scene parameters an experiment varies, how, and what it measures.

Layout (TOML, read with stdlib ``tomllib``)::

    [experiment]
    name = "pb_paper1"              # used in reports and as default run-label prefix
    design = "plackett_burman"      # plackett_burman | steepest_ascent | box_behnken | orthogonal_l4
                                    # | full_factorial | sweep
    source = "paper 1, Table 1"     # free text
    scene = "repose"                # optional: the YADE scene the runs are meant for
    label_prefix = "pb"             # optional: run descriptions pb01, pb02, ...
    center_points = 3               # box_behnken only
    n_steps = 4                     # steepest_ascent only (default 4)
    replicates = 1                  # optional, 1-20: fills per design point with distinct seeds (metering studies)

    [response]
    columns = ["repose_angle_deg"]  # response column(s); the first is the primary one
    goal = "target"                 # max | min | target (default target if target given, else max)
    target = 25.25                  # optional, in the response's units
    tolerance = 0.49                # optional

    [fixed]                         # scene parameters held constant (SI), written into every run
    poisson_wall = 0.29

    [[factors]]
    symbol = "D"                    # short name used in tables (unique)
    name = "Buckwheat-buckwheat static friction coefficient"
    parameter = "mus_seed_seed"     # the scene parameter it sets (unique; not for dummies)
    unit = "-"
    low = 0.24                      # SI, low < high
    high = 0.36
    kind = "continuous"             # continuous | integer | dummy   (or: dummy = true)
    levels = [0.24, 0.3, 0.36]      # full_factorial / sweep: explicit levels (low/high then = min/max)
    start = 0.24                    # steepest_ascent: first point and step (actual units)
    step = 0.12
    column = "mus_seed_seed"        # optional: column name in run/result tables (default: parameter,
                                    # for dummies "dummy_<symbol>")

Any unknown key, missing or inconsistent value raises :class:`seeddem.errors.InputError` naming the field.
"""
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from seeddem.errors import InputError

DESIGNS = ("plackett_burman", "steepest_ascent", "box_behnken", "orthogonal_l4", "full_factorial", "sweep",
           "adaptive")
KINDS = ("continuous", "integer", "dummy")
GOALS = ("max", "min", "target")
_TOP_KEYS = {"schema", "experiment", "response", "fixed", "factors"}
MAX_REPLICATES = 20
REPLICATING_SCENES = ("fluted_wheel",)   # the studies that honour experiment.replicates (seeddem.metering.study)
_EXP_KEYS = {"name", "design", "source", "scene", "label_prefix", "center_points", "n_steps", "replicates",
             "description", "notes"}
_RESP_KEYS = {"columns", "goal", "target", "tolerance", "units", "notes"}
_FACTOR_KEYS = {"symbol", "name", "parameter", "unit", "low", "high", "kind", "dummy", "levels", "start",
                "step", "column", "notes", "scale"}
#: how coded units map to actual ones: linear, or linear in log(value) (a coefficient whose effect saturates)
SCALES = ("linear", "log")
_DEFAULT_PREFIX = {"plackett_burman": "pb", "steepest_ascent": "sa", "box_behnken": "bbd",
                   "orthogonal_l4": "l4_", "full_factorial": "ff", "sweep": "sw",
                   "adaptive": "ad"}


@dataclass(frozen=True)
class Factor:
    symbol: str
    name: str
    parameter: str | None
    unit: str
    low: float
    high: float
    kind: str = "continuous"
    levels: tuple | None = None
    start: float | None = None
    step: float | None = None
    column: str = ""
    scale: str = "linear"

    @property
    def dummy(self):
        return self.kind == "dummy"

    @property
    def center(self):
        return 0.5 * (self.low + self.high)

    @property
    def half_range(self):
        return 0.5 * (self.high - self.low)

    def to_coded(self, x):
        """Actual -> coded (-1 at low, +1 at high; with scale 'log', linear in log(x))."""
        x = np.asarray(x, dtype=float)
        if self.scale == "log":
            lo, hi = np.log(self.low), np.log(self.high)
            return (np.log(x) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
        return (x - self.center) / self.half_range

    def to_actual(self, c):
        """Coded -> actual."""
        c = np.asarray(c, dtype=float)
        if self.scale == "log":
            lo, hi = np.log(self.low), np.log(self.high)
            return np.exp(0.5 * (lo + hi) + c * 0.5 * (hi - lo))
        return self.center + c * self.half_range


@dataclass(frozen=True)
class FactorSpec:
    name: str
    design: str
    factors: tuple
    responses: tuple
    fixed: dict = field(default_factory=dict)
    goal: str = "max"
    target: float | None = None
    tolerance: float | None = None
    center_points: int = 0
    n_steps: int = 4
    replicates: int = 1             # fills per design point (distinct random seeds); the study averages them
    label_prefix: str = ""
    scene: str | None = None
    source: str = ""
    path: str | None = None

    @property
    def real_factors(self):
        return tuple(f for f in self.factors if not f.dummy)

    @property
    def dummies(self):
        return tuple(f for f in self.factors if f.dummy)

    @property
    def symbols(self):
        return tuple(f.symbol for f in self.factors)

    @property
    def columns(self):
        """Table column of every factor, in factor order (dummies included)."""
        return tuple(f.column for f in self.factors)

    @property
    def response(self):
        """The primary response column."""
        return self.responses[0]

    def factor(self, symbol):
        for f in self.factors:
            if f.symbol == symbol:
                return f
        raise InputError("factors", f"no factor with symbol {symbol!r}; have {list(self.symbols)}")

    def bounds(self):
        """(low, high) of the real factors, shape (k, 2), actual units."""
        return np.array([[f.low, f.high] for f in self.real_factors], dtype=float)


# ---------------------------------------------------------------------------------------------- parsing

def _number(fld, value, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(fld, f"must be {'an integer' if integer else 'a finite number'}, got {value!r}")
    if integer and value != int(value):
        raise InputError(fld, f"must be an integer, got {value!r}")
    return int(value) if integer else float(value)


def _string(fld, value, required=True):
    if value is None and not required:
        return None
    if not isinstance(value, str) or not value.strip():
        raise InputError(fld, f"must be a non-empty string, got {value!r}")
    return value


def _identifier(fld, value):
    value = _string(fld, value)
    if not value.isidentifier():
        raise InputError(fld, f"must be a Python identifier (letters, digits, _), got {value!r}")
    return value


def _check_keys(fld, table, allowed):
    if not isinstance(table, dict):
        raise InputError(fld, f"must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InputError(f"{fld}.{unknown[0]}" if fld else unknown[0],
                         f"unknown key; allowed keys are {sorted(allowed)}")


def _parse_levels(fld, raw, integer):
    if not isinstance(raw, list) or len(raw) < 2:
        raise InputError(fld, f"must be a list of at least 2 numbers, got {raw!r}")
    levels = tuple(_number(f"{fld}[{i}]", v, integer) for i, v in enumerate(raw))
    if any(b <= a for a, b in zip(levels, levels[1:])):
        raise InputError(fld, f"must be strictly increasing, got {list(levels)}")
    return levels


def _parse_kind(fld, raw):
    kind = raw.get("kind")
    dummy = raw.get("dummy", False)
    if not isinstance(dummy, bool):
        raise InputError(f"{fld}.dummy", f"must be true or false, got {dummy!r}")
    if kind is None:
        return "dummy" if dummy else "continuous"
    if kind not in KINDS:
        raise InputError(f"{fld}.kind", f"must be one of {list(KINDS)}, got {kind!r}")
    if dummy and kind != "dummy":
        raise InputError(f"{fld}.kind", f"dummy = true contradicts kind = {kind!r}")
    return kind


def parse_factor(raw, index, n_steps=None):
    """One ``[[factors]]`` entry -> :class:`Factor` (``index`` only for error messages).

    With ``n_steps`` (steepest ascent) low/high may be left out: they default to the ends of the path
    start + k*step, k = 0..n_steps-1."""
    fld = f"factors[{index}]"
    _check_keys(fld, raw, _FACTOR_KEYS)
    symbol = _identifier(f"{fld}.symbol", raw.get("symbol"))
    fld = f"factors.{symbol}"
    name = _string(f"{fld}.name", raw.get("name"))
    kind = _parse_kind(fld, raw)
    integer = kind == "integer"
    unit = _string(f"{fld}.unit", raw.get("unit", "-"))
    if kind == "dummy":
        if raw.get("parameter") is not None:
            raise InputError(f"{fld}.parameter", "a dummy factor sets no scene parameter; remove it")
        parameter = None
        raw = {"low": -1, "high": 1, **raw}
    else:
        parameter = _identifier(f"{fld}.parameter", raw.get("parameter"))
    levels = None
    if "levels" in raw:
        levels = _parse_levels(f"{fld}.levels", raw["levels"], integer)
    start = _number(f"{fld}.start", raw["start"]) if "start" in raw else None
    step = _number(f"{fld}.step", raw["step"]) if "step" in raw else None
    if step is not None and step == 0:
        raise InputError(f"{fld}.step", "must be a non-zero number, got 0")
    if n_steps and start is not None and step is not None and "low" not in raw and "high" not in raw:
        ends = sorted((start, start + (n_steps - 1) * step))
        raw = {**raw, "low": ends[0], "high": ends[1]}
    for key in ("low", "high"):
        if key not in raw and levels is None:
            raise InputError(f"{fld}.{key}", "missing; give low and high (or a levels list)")
    low = _number(f"{fld}.low", raw["low"], integer) if "low" in raw else levels[0]
    high = _number(f"{fld}.high", raw["high"], integer) if "high" in raw else levels[-1]
    if not low < high:
        raise InputError(f"{fld}.low", f"must be < high ({high!r}), got {low!r}")
    if levels is not None and (levels[0] < low or levels[-1] > high):
        raise InputError(f"{fld}.levels", f"must lie in [low, high] = [{low}, {high}], got {list(levels)}")
    default_column = f"dummy_{symbol}" if kind == "dummy" else parameter
    column = _identifier(f"{fld}.column", raw.get("column", default_column))
    scale = raw.get("scale", "linear")
    if scale not in SCALES:
        raise InputError(f"{fld}.scale", f"must be one of {list(SCALES)}, got {scale!r}")
    if scale == "log" and not low > 0:
        raise InputError(f"{fld}.low", f"must be > 0 for scale = 'log', got {low!r}")
    return Factor(symbol=symbol, name=name, parameter=parameter, unit=unit, low=low, high=high, kind=kind,
                  levels=levels, start=start, step=step, column=column, scale=scale)


def _parse_response(raw):
    _check_keys("response", raw, _RESP_KEYS)
    cols = raw.get("columns")
    if isinstance(cols, str):
        cols = [cols]
    if not isinstance(cols, list) or not cols:
        raise InputError("response.columns", f"must be a non-empty list of column names, got {cols!r}")
    cols = tuple(_identifier(f"response.columns[{i}]", c) for i, c in enumerate(cols))
    if len(set(cols)) != len(cols):
        raise InputError("response.columns", f"duplicate names in {list(cols)}")
    target = _number("response.target", raw["target"]) if "target" in raw else None
    tol = None
    if "tolerance" in raw:
        tol = _number("response.tolerance", raw["tolerance"])
        if tol <= 0:
            raise InputError("response.tolerance", f"must be a number in (0, inf), got {tol!r}")
    goal = raw.get("goal", "target" if target is not None else "max")
    if goal not in GOALS:
        raise InputError("response.goal", f"must be one of {list(GOALS)}, got {goal!r}")
    if goal == "target" and target is None:
        raise InputError("response.target", "missing; goal = 'target' needs a target value")
    return cols, goal, target, tol


def _parse_fixed(raw):
    if not isinstance(raw, dict):
        raise InputError("fixed", f"must be a table of parameter = value, got {type(raw).__name__}")
    out = {}
    for key, v in raw.items():
        _identifier(f"fixed.{key}", key)
        if isinstance(v, bool) or isinstance(v, str):
            if isinstance(v, str) and (not v or any(c.isspace() for c in v) or "#" in v):
                raise InputError(f"fixed.{key}", f"strings must be non-empty without blanks or '#', got {v!r}")
            out[key] = v
        else:
            out[key] = _number(f"fixed.{key}", v, integer=isinstance(v, int))
    return out


def _check_unique(factors, fixed, responses):
    for attr in ("symbol", "parameter", "column"):
        seen = set()
        for f in factors:
            v = getattr(f, attr)
            if v is None:
                continue
            if v in seen:
                raise InputError(f"factors.{f.symbol}.{attr}", f"duplicate {attr} {v!r}")
            seen.add(v)
    for f in factors:
        if f.parameter is not None and f.parameter in fixed:
            raise InputError(f"fixed.{f.parameter}", f"is also varied by factor {f.symbol}; remove one")
        if f.column in responses:
            raise InputError(f"factors.{f.symbol}.column", f"{f.column!r} is also a response column")
    for r in responses:
        if r in fixed:
            raise InputError(f"fixed.{r}", "is also a response column")


def _check_design(design, factors):
    real = [f for f in factors if not f.dummy]
    dummies = [f for f in factors if f.dummy]
    if not real:
        raise InputError("factors", "need at least one non-dummy factor")
    if dummies and design != "plackett_burman":
        raise InputError(f"factors.{dummies[0].symbol}.kind", f"dummy factors only make sense in "
                         f"plackett_burman designs, not {design!r}")
    logs = [f for f in factors if f.scale == "log"]
    if logs and design != "adaptive":
        # the regression designs fit polynomials in linear coded units (their centre points, steepest-ascent
        # steps and optimum are linear in the factor); only the adaptive search's trend uses the log scale
        raise InputError(f"factors.{logs[0].symbol}.scale", f"'log' is for adaptive designs only, not {design!r}; "
                         "accepted here: 'linear'")
    if design == "plackett_burman" and len(factors) > 23:
        raise InputError("factors", f"plackett_burman supports at most 23 columns, got {len(factors)}")
    if design == "box_behnken" and len(real) < 3:
        raise InputError("factors", f"box_behnken needs at least 3 factors, got {len(real)}")
    if design == "orthogonal_l4" and len(factors) != 3:
        raise InputError("factors", f"orthogonal_l4 needs exactly 3 factors, got {len(factors)}")
    if design == "sweep":
        if len(factors) != 1:
            raise InputError("factors", f"sweep needs exactly 1 factor, got {len(factors)}")
        if factors[0].levels is None:
            raise InputError(f"factors.{factors[0].symbol}.levels", "missing; a sweep lists its levels")
    if design == "steepest_ascent":
        for f in real:
            for key in ("start", "step"):
                if getattr(f, key) is None:
                    raise InputError(f"factors.{f.symbol}.{key}", "missing; steepest_ascent needs start and step")
    if design in ("plackett_burman", "box_behnken", "orthogonal_l4"):
        for f in factors:
            if f.levels is not None and len(f.levels) != (3 if design == "box_behnken" else 2):
                raise InputError(f"factors.{f.symbol}.levels", f"{design} uses low/high only, got {list(f.levels)}")
    if design == "box_behnken":
        for f in real:
            if f.kind == "integer" and (f.low + f.high) % 2:
                raise InputError(f"factors.{f.symbol}.low", "integer factor needs an integer centre level")


def parse_factor_spec(data, path=None):
    """A parsed TOML document (dict) -> :class:`FactorSpec`."""
    _check_keys("", data, _TOP_KEYS)
    if "schema" in data and data["schema"] != "seeddem.factors/1":
        raise InputError("schema", f"must be 'seeddem.factors/1', got {data['schema']!r}")
    exp = data.get("experiment")
    if exp is None:
        raise InputError("experiment", "missing [experiment] table")
    _check_keys("experiment", exp, _EXP_KEYS)
    name = _string("experiment.name", exp.get("name"))
    design = exp.get("design")
    if design not in DESIGNS:
        raise InputError("experiment.design", f"must be one of {list(DESIGNS)}, got {design!r}")
    n_steps = _number("experiment.n_steps", exp.get("n_steps", 4), integer=True)
    if n_steps < 2:
        raise InputError("experiment.n_steps", f"must be an integer in [2, inf], got {n_steps}")
    raw_factors = data.get("factors")
    if not isinstance(raw_factors, list) or not raw_factors:
        raise InputError("factors", "missing; give at least one [[factors]] entry")
    factors = tuple(parse_factor(raw, i, n_steps if design == "steepest_ascent" else None)
                    for i, raw in enumerate(raw_factors))
    if "response" not in data:
        raise InputError("response", "missing [response] table with columns = [...]")
    responses, goal, target, tol = _parse_response(data["response"])
    fixed = _parse_fixed(data.get("fixed", {}))
    _check_unique(factors, fixed, responses)
    _check_design(design, factors)
    center_points = 0
    if design == "box_behnken":
        center_points = _number("experiment.center_points", exp.get("center_points", 3), integer=True)
        if center_points < 1:
            raise InputError("experiment.center_points", f"must be an integer in [1, inf], got {center_points}")
    elif "center_points" in exp:
        raise InputError("experiment.center_points", f"only used by box_behnken, not {design!r}")
    replicates = _number("experiment.replicates", exp.get("replicates", 1), integer=True)
    if not 1 <= replicates <= MAX_REPLICATES:
        raise InputError("experiment.replicates", f"must be an integer in [1, {MAX_REPLICATES}], got {replicates}")
    if replicates > 1 and exp.get("scene") not in REPLICATING_SCENES:
        raise InputError("experiment.replicates", f"only the studies of scene {' / '.join(REPLICATING_SCENES)} "
                                                  f"run replicate fills (seeddem.metering.study); got scene "
                                                  f"{exp.get('scene')!r}: leave replicates at 1")
    prefix = exp.get("label_prefix", _DEFAULT_PREFIX[design])
    if not isinstance(prefix, str) or not prefix or any(c.isspace() or c == "#" for c in prefix):
        raise InputError("experiment.label_prefix", f"must be a non-empty string without blanks, got {prefix!r}")
    return FactorSpec(name=name, design=design, factors=factors, responses=responses, fixed=fixed, goal=goal,
                      target=target, tolerance=tol, center_points=center_points, n_steps=n_steps,
                      replicates=replicates, label_prefix=prefix,
                      scene=_string("experiment.scene", exp.get("scene"), required=False),
                      source=str(exp.get("source", "")), path=None if path is None else str(path))


def load_factor_file(path):
    """Read and validate a factor file (TOML) -> :class:`FactorSpec`."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("factors_file", f"no such file: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("factors_file", f"{path}: not valid TOML ({exc})") from None
    return parse_factor_spec(data, path=path)
