"""Random sampling of a sweep: one distribution per parameter, seeded draws.

A spec's ``[sample]`` table (``docs/sweeps.md``, "Random sampling")::

    [sample]
    seed = 2024
    draws = 20
    [sample.parameters]
    "cms.mass_kg" = { distribution = "normal", mean = 140.0, std = 7.0, low = 120.0 }
    "actuator.hydraulic.bulk_modulus_pa" = { distribution = "lognormal", median = 0.69e9,
                                             sigma = 0.3 }
    "actuator.seal_friction_n" = { distribution = "uniform", low = 0.0, high = 300.0 }

Distributions (every parameter optionally truncated to ``[low, high]``):

``normal``
    ``mean``, ``std`` (> 0).
``uniform``
    ``low``, ``high`` (required; ``low < high``).
``lognormal``
    ``median`` and ``sigma`` (the standard deviation of ``ln x``), or ``mean`` and ``std``
    of ``x`` itself (converted: ``sigma^2 = ln(1 + (std/mean)^2)``,
    ``median = mean / sqrt(1 + (std/mean)^2)``).

Truncation renormalises the distribution inside ``[low, high]`` (inverse-CDF sampling of
the truncated distribution, :mod:`scipy.stats`); nothing is clipped, so no probability
piles up on a bound. A hydraulic parameter (``actuator.hydraulic.<p>``) is always truncated
to its physical bounds (:data:`sstt_mj.experimental.hydraulic.PARAMETER_BOUNDS`): its
``low``/``high`` may narrow them but a bound outside them is refused, as is a distribution
with less than :data:`MIN_MASS_INSIDE` of its probability inside the bounds (a spec in the
wrong units, most likely).

Reproducible: each parameter draws from its own stream, seeded by ``(seed, CRC-32 of the
parameter's name)`` (:class:`numpy.random.SeedSequence`), one uniform number per draw. So the
same seed gives the same values whatever the worker count, the order of the parameters, or
which other parameters are sampled, and raising ``draws`` keeps the first draws (a sweep
folder resumes them).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np
from scipy import stats

from sstt_mj.config import ConfigError

KINDS = {"normal": ("mean", "std"), "uniform": ("low", "high"),
         "lognormal": ("median", "sigma")}
"""Distribution name -> its two parameters (lognormal also takes ``mean``, ``std``)."""
BOUND_KEYS = ("low", "high")
MIN_MASS_INSIDE = 0.01
"""A distribution must put at least this share of its probability inside its bounds."""
MAX_DRAWS = 1_000_000


class SampleError(ConfigError):
    """A ``[sample]`` table that cannot be used (the message names the key)."""


@dataclass(frozen=True)
class Distribution:
    """One sampled parameter.

    Attributes
    ----------
    key : str
        The spec key, e.g. ``"actuator.hydraulic.bulk_modulus_pa"``.
    stream_key : str
        The name that seeds its stream (today's spelling of the key).
    kind : str
        ``"normal"``, ``"uniform"`` or ``"lognormal"``.
    spec : dict
        The table as written in the spec (``distribution`` and its parameters).
    loc, scale : float
        ``mean, std`` of the normal (of ``ln x`` for the lognormal); ``low, high - low``
        of the uniform.
    low, high : float
        The truncation (``-inf``/``inf`` for none).
    """

    key: str
    stream_key: str
    kind: str
    spec: dict
    loc: float
    scale: float
    low: float
    high: float

    def _standard_bounds(self) -> tuple[float, float]:
        """The truncation in units of the underlying standard normal."""
        lo, hi = self.low, self.high
        if self.kind == "lognormal":
            lo = math.log(lo) if lo > 0 else -math.inf
            hi = math.log(hi) if math.isfinite(hi) else math.inf
        return (lo - self.loc) / self.scale, (hi - self.loc) / self.scale

    def mass_inside(self) -> float:
        """The share of the untruncated distribution inside ``[low, high]``."""
        if self.kind == "uniform":
            return 1.0
        a, b = self._standard_bounds()
        return float(stats.norm.cdf(b) - stats.norm.cdf(a))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The truncated distribution's quantiles at ``u`` in [0, 1)."""
        if self.kind == "uniform":
            return self.low + u * (self.high - self.low)
        a, b = self._standard_bounds()
        z = stats.truncnorm.ppf(u, a, b)
        x = self.loc + self.scale * z
        x = np.exp(x) if self.kind == "lognormal" else x
        return np.clip(x, self.low, self.high)  # only rounding can cross a bound

    def draws(self, seed: int, n: int) -> np.ndarray:
        """The first ``n`` draws of this parameter's stream under ``seed``."""
        ss = np.random.SeedSequence([seed, zlib.crc32(self.stream_key.encode())])
        return self.ppf(np.random.default_rng(ss).random(n))

    def describe(self) -> str:
        """The distribution in words, e.g. ``lognormal(median 6.9e+08, sigma 0.3) in
        [3e+08, 1.7e+09]``."""
        if self.kind == "uniform":
            return f"uniform({self.low:.4g}, {self.high:.4g})"
        if self.kind == "normal":
            text = f"normal(mean {self.loc:.4g}, std {self.scale:.4g})"
        else:
            text = f"lognormal(median {math.exp(self.loc):.4g}, sigma {self.scale:.4g})"
        if math.isfinite(self.low) or math.isfinite(self.high):
            text += f" in [{self.low:.4g}, {self.high:.4g}]"
        return text


@dataclass(frozen=True)
class Sample:
    """A parsed ``[sample]`` table: the seed, the number of draws, the distributions."""

    seed: int
    draws: int
    parameters: dict[str, Distribution]

    def values(self) -> list[dict[str, float]]:
        """``draws`` dicts ``{key: value}``, in draw order."""
        cols = {k: d.draws(self.seed, self.draws) for k, d in self.parameters.items()}
        return [{k: float(v[i]) for k, v in cols.items()} for i in range(self.draws)]

    def to_dict(self) -> dict:
        """The table as a spec writes it."""
        return {"seed": self.seed, "draws": self.draws,
                "parameters": {k: dict(d.spec) for k, d in self.parameters.items()}}


def _number(table: dict, name: str, where: str) -> float:
    value = table[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise SampleError(f"{where}: {name} must be a finite number, got {value!r}")
    return float(value)


def parse_distribution(key: str, table, where: str, stream_key: str | None = None,
                       bounds: tuple[float, float] | None = None) -> Distribution:
    """One parameter's distribution table, checked.

    Parameters
    ----------
    key : str
        The spec key (named in every error).
    table : dict
        ``{distribution = "...", ...}`` as in the spec.
    where : str
        Where the table is (the spec file and table), for the errors.
    stream_key : str, optional
        The name that seeds the stream (default ``key``).
    bounds : (float, float), optional
        Physical bounds the draws must stay in (a hydraulic parameter's).

    Raises
    ------
    SampleError
    """
    where = f"{where} {key!r}"
    if not isinstance(table, dict) or "distribution" not in table:
        raise SampleError(f"{where}: must be a table with a distribution, e.g. "
                          "{ distribution = \"normal\", mean = 1.0, std = 0.1 }")
    kind = table["distribution"]
    if kind not in KINDS:
        raise SampleError(f"{where}: distribution {kind!r}: unknown "
                          f"(known: {', '.join(KINDS)})")
    allowed = set(KINDS[kind]) | set(BOUND_KEYS) | {"distribution"}
    if kind == "lognormal":
        allowed |= {"mean", "std"}
    for name in table:
        if name not in allowed:
            raise SampleError(f"{where}: unknown key {name!r} for a {kind} distribution "
                              f"(known: {', '.join(sorted(allowed - {'distribution'}))})")
    low = _number(table, "low", where) if "low" in table else -math.inf
    high = _number(table, "high", where) if "high" in table else math.inf
    if kind == "uniform":
        for name in BOUND_KEYS:
            if name not in table:
                raise SampleError(f"{where}: a uniform distribution needs low and high")
        loc, scale = low, high - low
    elif kind == "normal":
        for name in ("mean", "std"):
            if name not in table:
                raise SampleError(f"{where}: a normal distribution needs mean and std")
        loc, scale = _number(table, "mean", where), _number(table, "std", where)
        if scale <= 0:
            raise SampleError(f"{where}: std must be > 0, got {scale!r}")
    else:
        if {"median", "sigma"} <= set(table) and not {"mean", "std"} & set(table):
            median, sigma = _number(table, "median", where), _number(table, "sigma", where)
            if median <= 0 or sigma <= 0:
                raise SampleError(f"{where}: median and sigma must be > 0")
        elif {"mean", "std"} <= set(table) and not {"median", "sigma"} & set(table):
            mean, std = _number(table, "mean", where), _number(table, "std", where)
            if mean <= 0 or std <= 0:
                raise SampleError(f"{where}: mean and std must be > 0")
            sigma = math.sqrt(math.log1p((std / mean) ** 2))
            median = mean / math.sqrt(1.0 + (std / mean) ** 2)
        else:
            raise SampleError(f"{where}: a lognormal distribution needs median and sigma "
                              "(of ln x), or mean and std (of x), not a mix")
        loc, scale = math.log(median), sigma
        low = max(low, 0.0) if "low" not in table else low
        if low < 0:
            raise SampleError(f"{where}: low must be >= 0 for a lognormal, got {low!r}")
    if not low < high:
        raise SampleError(f"{where}: low must be below high, got [{low!r}, {high!r}]")
    if bounds is not None:
        blo, bhi = bounds
        for name, value in (("low", low), ("high", high)):
            if name in table and not blo <= value <= bhi:
                raise SampleError(f"{where}: {name} = {value!r} is outside the parameter's "
                                  f"physical bounds [{blo:g}, {bhi:g}]")
        low, high = max(low, blo), min(high, bhi)
    dist = Distribution(key, stream_key or key, kind, dict(table), loc, scale, low, high)
    inside = dist.mass_inside()
    if inside < MIN_MASS_INSIDE:
        raise SampleError(f"{where}: only {inside:.2g} of the {dist.describe()} "
                          f"distribution's probability lies inside [{low:g}, {high:g}] "
                          f"(at least {MIN_MASS_INSIDE:g} needed): check its units")
    return dist


def parse_sample(table, where: str, flatten, bounds_of, stream_key_of) -> Sample:
    """A spec's ``[sample]`` table, checked.

    Parameters
    ----------
    table : dict
        The ``[sample]`` table.
    where : str
        The spec file, for the errors.
    flatten : callable
        ``flatten(parameters_table, where) -> {key: table}`` (checks the keys).
    bounds_of : callable
        ``bounds_of(key) -> (low, high) or None``, and raises for a key that cannot be
        sampled.
    stream_key_of : callable
        ``stream_key_of(key) -> str``, today's spelling of the key.
    """
    sub = f"{where}: [sample.parameters]"
    where = f"{where}: [sample]"
    if not isinstance(table, dict):
        raise SampleError(f"{where} must be a table (seed, draws, [sample.parameters])")
    for name in table:
        if name not in ("seed", "draws", "parameters"):
            raise SampleError(f"{where}: unknown key {name!r} (known: seed, draws, "
                              "parameters)")
    for name in ("seed", "draws", "parameters"):
        if name not in table:
            raise SampleError(f"{where}: {name} is missing")
    seed, draws = table["seed"], table["draws"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SampleError(f"{where}: seed must be an integer >= 0, got {seed!r}")
    if isinstance(draws, bool) or not isinstance(draws, int) or not 1 <= draws <= MAX_DRAWS:
        raise SampleError(f"{where}: draws must be an integer in 1..{MAX_DRAWS}, "
                          f"got {draws!r}")
    params = table["parameters"]
    if not isinstance(params, dict) or not params:
        raise SampleError(f"{sub} must be a non-empty table of distributions")
    flat = flatten(params, sub)
    dists = {}
    for key, spec in flat.items():
        dists[key] = parse_distribution(key, spec, sub, stream_key_of(key),
                                        bounds_of(key))
    streams = [d.stream_key for d in dists.values()]
    for s in set(streams):
        if streams.count(s) > 1:
            both = [k for k, d in dists.items() if d.stream_key == s]
            raise SampleError(f"{sub}: {' and '.join(map(repr, both))} are the "
                              "same field (an old and a new spelling): keep one")
    return Sample(seed, draws, dists)
