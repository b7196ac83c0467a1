"""The chi-square distribution of the SPmodel gates: its quantiles and its upper tail.

The same calls as ``scipy.stats.chi2`` (``ppf(p, dof)``, ``isf(q, dof)``, ``sf(x, dof)``),
made with scipy.special's incomplete gamma functions: importing scipy.stats takes most of
a second, which every node and command that gates a measurement would pay at start.
"""

from scipy.special import chdtrc, chdtri


def ppf(p, dof):
    """The quantile at probability ``p`` of the chi-square distribution of ``dof`` degrees
    of freedom: the ``x`` with ``P(X <= x) = p``."""
    return chdtri(dof, 1.0 - p)


def isf(q, dof):
    """The quantile at upper-tail probability ``q``: the ``x`` with ``P(X > x) = q``."""
    return chdtri(dof, q)


def sf(x, dof):
    """The upper tail ``P(X > x)``."""
    return chdtrc(dof, x)
