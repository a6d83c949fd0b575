"""Duration laws of a plan library: how long each terminal action lasts, and the gap between two actions.

Each law is a **log-normal** written by its median (seconds) and ``sigma`` (the standard deviation of the
log-duration): ``log D ~ Normal(log median, sigma²)``. Real action durations are positive and right-skewed
(Breakfast: a median of 6 s, a mean of 14 s), which a log-normal fits with two numbers; its survival
function gives the expected *remaining* time of an action already under way in closed form.

- ``actions``: one law per terminal (the library-wide law);
- ``goals``: optional laws per (goal, terminal) where the goal changes how long an action takes
  (``pour_milk`` is short for coffee, longer for cereals);
- ``gap``: the time from the end of one action to the start of the next, a log-normal with an atom
  ``p_zero`` at 0 (annotated streams often have back-to-back segments).

YAML (``docs/plan-library-format.md``, "Durations")::

    durations:
      actions:
        pour_milk: {median: 4.2, sigma: 0.7, n: 83}
      goals:
        cereals: {pour_milk: {median: 6.0, sigma: 0.5, n: 20}}
      gap: {p_zero: 0.6, median: 1.5, sigma: 1.1, n: 400}

>>> law = LogNormal(median=4.0, sigma=0.5)
>>> round(law.mean, 3), round(law.quantile(0.5), 3)
(4.533, 4.0)
>>> round(law.expected_remaining(0.0), 3) == round(law.mean, 3)
True
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from parc.plan.problems import LibraryFieldError

__all__ = ["DurationModel", "LogNormal", "durations_from_dict", "durations_to_dict", "fit_lognormal"]

_SQRT2 = math.sqrt(2.0)
MIN_SIGMA = 0.05  # a law fitted on one or two equal durations: not a point mass
MIN_SECONDS = 1e-3


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / _SQRT2))


def _probit(q: float) -> float:
    """Inverse of the standard normal CDF (Acklam's rational approximation, refined by one Newton step)."""
    if not 0.0 < q < 1.0:
        msg = f"quantile: expected a probability in (0, 1), found {q}"
        raise ValueError(msg)
    a = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02, 1.383577518672690e02,
         -3.066479806614716e01, 2.506628277459239e00)  # fmt: skip
    b = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02, 6.680131188771972e01,
         -1.328068155288572e01)  # fmt: skip
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00, -2.549732539343734e00,
         4.374664141464968e00, 2.938163982698783e00)  # fmt: skip
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
    if q < 0.02425:
        r = math.sqrt(-2 * math.log(q))
        x = (((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) / (
            (((d[0] * r + d[1]) * r + d[2]) * r + d[3]) * r + 1
        )
    elif q > 1 - 0.02425:
        r = math.sqrt(-2 * math.log(1 - q))
        x = -(((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) / (
            (((d[0] * r + d[1]) * r + d[2]) * r + d[3]) * r + 1
        )
    else:
        r = q - 0.5
        s = r * r
        x = (
            (((((a[0] * s + a[1]) * s + a[2]) * s + a[3]) * s + a[4]) * s + a[5])
            * r
            / (((((b[0] * s + b[1]) * s + b[2]) * s + b[3]) * s + b[4]) * s + 1)
        )
    e = _phi(x) - q
    return x - e * math.sqrt(2 * math.pi) * math.exp(x * x / 2)


@dataclass(frozen=True)
class LogNormal:
    """``log D ~ Normal(log median, sigma²)``, with an optional atom ``p_zero`` at 0 (gaps); ``n``: the
    number of durations it was fitted on (0: given by hand)."""

    median: float
    sigma: float
    n: int = 0
    p_zero: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.median) and self.median > 0):
            msg = f"median: expected a positive number of seconds, found {self.median}"
            raise ValueError(msg)
        if not (math.isfinite(self.sigma) and self.sigma > 0):
            msg = f"sigma: expected a positive log-scale spread, found {self.sigma}"
            raise ValueError(msg)
        if not 0.0 <= self.p_zero < 1.0:
            msg = f"p_zero: expected a probability in [0, 1), found {self.p_zero}"
            raise ValueError(msg)

    @property
    def mu(self) -> float:
        return math.log(self.median)

    @property
    def mean(self) -> float:
        return (1.0 - self.p_zero) * math.exp(self.mu + self.sigma**2 / 2)

    def logpdf(self, seconds: float) -> float:
        """Log density of a (positive) duration; a duration of 0 gets the atom (or a floor)."""
        x = max(seconds, MIN_SECONDS)
        if seconds <= 0 and self.p_zero > 0:
            return math.log(self.p_zero)
        z = (math.log(x) - self.mu) / self.sigma
        return math.log1p(-self.p_zero) - 0.5 * z * z - math.log(x * self.sigma * math.sqrt(2 * math.pi))

    def survival(self, seconds: float) -> float:
        """``P(D > seconds)``."""
        if seconds <= 0:
            return 1.0 - self.p_zero if seconds == 0 else 1.0
        return (1.0 - self.p_zero) * (1.0 - _phi((math.log(seconds) - self.mu) / self.sigma))

    def quantile(self, q: float) -> float:
        """The ``q`` quantile in seconds (0 for the part of ``q`` in the atom at 0)."""
        if q <= self.p_zero:
            return 0.0
        qq = (q - self.p_zero) / (1.0 - self.p_zero)
        return math.exp(self.mu + self.sigma * _probit(min(max(qq, 1e-12), 1 - 1e-12)))

    def expected_remaining(self, elapsed: float) -> float:
        """``E[D − elapsed | D > elapsed]``: the expected time left of an action under way for ``elapsed`` s."""
        if elapsed <= 0:
            return self.mean / (1.0 - self.p_zero) if self.p_zero > 0 and elapsed == 0 else self.mean
        s = 1.0 - _phi((math.log(elapsed) - self.mu) / self.sigma)
        if s < 1e-12:  # far in the tail: the log-normal's mean residual life grows ~ linearly
            return elapsed * self.sigma**2 / max(math.log(elapsed) - self.mu, 1e-9)
        part = math.exp(self.mu + self.sigma**2 / 2) * _phi((self.mu + self.sigma**2 - math.log(elapsed)) / self.sigma)
        return max(part / s - elapsed, 0.0)

    def remaining_quantile(self, elapsed: float, q: float) -> float:
        """The ``q`` quantile of the remaining time given ``D > elapsed``."""
        s = self.survival(max(elapsed, 0.0)) / (1.0 - self.p_zero)
        target = 1.0 - s * (1.0 - q)  # P(D <= t) for the total duration t
        t = math.exp(self.mu + self.sigma * _probit(min(max(target, 1e-12), 1 - 1e-12)))
        return max(t - max(elapsed, 0.0), 0.0)

    def to_dict(self) -> dict[str, float | int]:
        out: dict[str, float | int] = {"median": round(self.median, 4), "sigma": round(self.sigma, 4)}
        if self.n:
            out["n"] = self.n
        if self.p_zero:
            out = {"p_zero": round(self.p_zero, 4), **out}
        return out


def fit_lognormal(values: Iterable[float], *, gap: bool = False, prior: LogNormal | None = None) -> LogNormal | None:
    """Maximum-likelihood log-normal of ``values`` (seconds); ``gap``: zeros go to the atom ``p_zero``.

    ``prior``: shrink a law fitted on few values towards it (as if it had contributed 3 values), so that a
    per-goal law of 2 durations is not a spike. ``None`` when there is no positive value.
    """
    vals = [float(v) for v in values if math.isfinite(float(v))]
    pos = [max(v, MIN_SECONDS) for v in vals if v > 0 or not gap]
    if not pos:
        return None
    logs = [math.log(v) for v in pos]
    n = len(logs)
    mu = sum(logs) / n
    var = sum((x - mu) ** 2 for x in logs) / n
    if prior is not None:
        k = 3.0
        pm, ps = prior.mu, prior.sigma
        mu_s = (n * mu + k * pm) / (n + k)
        var = (n * (var + (mu - mu_s) ** 2) + k * (ps**2 + (pm - mu_s) ** 2)) / (n + k)
        mu = mu_s
    sigma = max(math.sqrt(var), MIN_SIGMA)
    p_zero = (len(vals) - n) / len(vals) if gap and vals else 0.0
    return LogNormal(median=math.exp(mu), sigma=sigma, n=n, p_zero=min(p_zero, 0.999))


@dataclass(frozen=True)
class DurationModel:
    """Duration laws per terminal, per (goal, terminal), and of the gap between actions (module doc)."""

    actions: tuple[tuple[str, LogNormal], ...] = ()
    goals: tuple[tuple[str, str, LogNormal], ...] = ()
    gap: LogNormal | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_action", dict(self.actions))
        object.__setattr__(self, "_by_goal", {(g, a): law for g, a, law in self.goals})

    def law(self, action: str, goal: str | None = None) -> LogNormal | None:
        """The duration law of ``action`` (in ``goal`` when the library has one for it), or ``None``."""
        if goal is not None:
            hit: LogNormal | None = self._by_goal.get((goal, action))  # type: ignore[attr-defined]
            if hit is not None:
                return hit
        return self._by_action.get(action)  # type: ignore[attr-defined, no-any-return]

    def check(self, terminals: Sequence[str], goals: Sequence[str]) -> None:
        """:class:`LibraryFieldError` naming the field when a law names an unknown terminal or goal."""
        ts, gs = set(terminals), set(goals)
        for a, _ in self.actions:
            if a not in ts:
                raise LibraryFieldError(f"durations.actions.{a}", f"undefined terminal action {a!r}")
        for g, a, _ in self.goals:
            if g not in gs:
                raise LibraryFieldError(f"durations.goals.{g}", f"undefined goal {g!r}")
            if a not in ts:
                raise LibraryFieldError(f"durations.goals.{g}.{a}", f"undefined terminal action {a!r}")


def _law(d: Any, where: str) -> LogNormal:
    if not isinstance(d, Mapping):
        raise LibraryFieldError(where, f"expected a mapping {{median: s, sigma: x}}, found {type(d).__name__}")
    bad = sorted(set(d) - {"median", "sigma", "n", "p_zero"})
    if bad:
        raise LibraryFieldError(f"{where}.{bad[0]}", f"unknown key {bad[0]!r} (expected median, sigma, n, p_zero)")
    for key in ("median", "sigma"):
        if key not in d:
            raise LibraryFieldError(where, f"missing key {key!r} (expected median and sigma)")
    try:
        n = d.get("n", 0)
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"n: expected a count >= 0, found {n!r}")
        vals = {k: d[k] for k in ("median", "sigma", "p_zero") if k in d}
        for k, v in vals.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{k}: expected a number, found {v!r}")
        return LogNormal(median=float(d["median"]), sigma=float(d["sigma"]), n=n, p_zero=float(d.get("p_zero", 0.0)))
    except ValueError as err:
        raise LibraryFieldError(where, str(err)) from None


def durations_from_dict(d: Any, where: str = "durations") -> DurationModel:
    """A :class:`DurationModel` from its YAML form (plain values); errors name the field path."""
    if not isinstance(d, Mapping):
        raise LibraryFieldError(where, f"expected a mapping with actions, goals, gap; found {type(d).__name__}")
    bad = sorted(set(d) - {"actions", "goals", "gap"})
    if bad:
        raise LibraryFieldError(f"{where}.{bad[0]}", f"unknown key {bad[0]!r} (expected actions, goals, gap)")
    acts = d.get("actions") or {}
    if not isinstance(acts, Mapping):
        raise LibraryFieldError(f"{where}.actions", "expected a mapping terminal -> {median, sigma}")
    actions = tuple((str(a), _law(v, f"{where}.actions.{a}")) for a, v in acts.items())
    goals_d = d.get("goals") or {}
    if not isinstance(goals_d, Mapping):
        raise LibraryFieldError(f"{where}.goals", "expected a mapping goal -> {terminal: {median, sigma}}")
    per_goal: list[tuple[str, str, LogNormal]] = []
    for g, m in goals_d.items():
        if not isinstance(m, Mapping):
            raise LibraryFieldError(f"{where}.goals.{g}", "expected a mapping terminal -> {median, sigma}")
        per_goal.extend((str(g), str(a), _law(v, f"{where}.goals.{g}.{a}")) for a, v in m.items())
    gap = _law(d["gap"], f"{where}.gap") if d.get("gap") is not None else None
    return DurationModel(actions, tuple(per_goal), gap)


def durations_to_dict(model: DurationModel) -> dict[str, Any]:
    """The YAML form of :func:`durations_from_dict` (plain values)."""
    out: dict[str, Any] = {}
    if model.actions:
        out["actions"] = {a: law.to_dict() for a, law in model.actions}
    if model.goals:
        by: dict[str, dict[str, Any]] = {}
        for g, a, law in model.goals:
            by.setdefault(g, {})[a] = law.to_dict()
        out["goals"] = by
    if model.gap is not None:
        out["gap"] = model.gap.to_dict()
    return out
