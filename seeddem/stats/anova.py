"""ANOVA rows and tables, F-test p-values, argument checks shared by the statistics modules."""
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as sps

from seeddem.errors import InputError


def _vector(name, y):
    y = np.asarray(y, dtype=float).ravel()
    if y.size == 0 or not np.all(np.isfinite(y)):
        raise InputError(name, "must be a non-empty array of finite numbers")
    return y


def _matrix(name, x, n_rows=None):
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or not np.all(np.isfinite(x)):
        raise InputError(name, "must be a 2-D array of finite numbers")
    if n_rows is not None and x.shape[0] != n_rows:
        raise InputError(name, f"must have {n_rows} rows (one per response value), got {x.shape[0]}")
    return x


def f_pvalue(f_value, df_num, df_den):
    """Upper-tail p of an F statistic (NaN where undefined)."""
    if not (df_num > 0 and df_den > 0) or not np.isfinite(f_value):
        return float("nan")
    return float(sps.f.sf(f_value, df_num, df_den))


def relative_error_pct(value, reference):
    """100 |value - reference| / |reference| (elementwise)."""
    return 100.0 * np.abs(np.asarray(value, float) - reference) / abs(reference)


@dataclass(frozen=True)
class AnovaRow:
    source: str
    ss: float
    df: int
    ms: float = float("nan")
    f: float = float("nan")
    p: float = float("nan")
    effect: float = float("nan")           # screening designs only
    contribution_pct: float = float("nan")  # screening designs only


@dataclass(frozen=True)
class Anova:
    rows: tuple
    alpha: float = 0.05
    kind: str = "rsm"        # "screening" or "rsm"
    stats: dict = field(default_factory=dict)

    def row(self, source):
        for r in self.rows:
            if r.source == source:
                return r
        raise KeyError(source)

    @property
    def sources(self):
        return tuple(r.source for r in self.rows)
