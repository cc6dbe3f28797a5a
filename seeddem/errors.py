"""The package's two error types: bad input (it names the field and the accepted range, in one line), and an
optimiser that did not converge (it names the search and what the optimiser said), which is reported and never
silently replaced by a point the optimiser did not accept."""


class InputError(ValueError):
    def __init__(self, field, message):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


def require_range(field, value, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """Check lo <= value <= hi (open ends where asked); return the value or raise InputError."""
    kind = "an integer" if integer else "a number"
    lo_b = "(" if lo_open else "["
    hi_b = ")" if hi_open else "]"
    rng = f"{lo_b}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{hi_b}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"must be {kind} in {rng}, got {value!r}") from None
    if v != v or (integer and (isinstance(value, bool) or v != int(v))):
        raise InputError(field, f"must be {kind} in {rng}, got {value!r}")
    bad = (lo is not None and (v < lo or (lo_open and v == lo))) or \
          (hi is not None and (v > hi or (hi_open and v == hi)))
    if bad:
        raise InputError(field, f"must be {kind} in {rng}, got {value!r}")
    return int(v) if integer else v


class OptimiserFailure(RuntimeError):
    """No start of a numerical search converged; ``what`` names the search, ``messages`` what scipy said."""

    def __init__(self, what, messages):
        self.what = what
        self.messages = list(messages)
        distinct = sorted(set(self.messages))
        super().__init__(f"{what}: no start converged ({len(self.messages)} tried; scipy: {'; '.join(distinct)})")
