"""What every answer of the engine says of itself, in typed fields: how it was found and how
exact it is. Each result type (:class:`~rtplan.mdp.solve.Solution`,
:class:`~rtplan.mdp.reach.Reachability`, :class:`~rtplan.mdp.props.check.CheckResult`,
:class:`~rtplan.mdp.constrained.ConstrainedResult`) is one of these with its own values."""

from __future__ import annotations

from dataclasses import dataclass

EXACT = "exact up to rounding"


@dataclass(frozen=True, kw_only=True)
class Answer:
    """How an answer was found, and how exact it is.

    Attributes
    ----------
    method : str
        How it was found, in words, for people (what the tables print).
    algorithm : str
        The same as a name a program may test: ``backward-induction``, ``graph`` (the graph
        pre-computation decided everything), ``exact`` (sparse LU solves, improved to a
        fixpoint), ``policy-iteration``, ``value-iteration``, ``optimistic``, ``interval``,
        ``linear-solve``, ``one-step``, ``lp``, ``lagrangian``.
    iterations : int
        Rounds of backward induction, sweeps, improvements or backward inductions done.
    converged : bool
        Whether the stopping rule was met.
    stopping_rule : str
        What ``converged`` is judged on, in words.
    residual : float
        ``||T v - v||_inf`` of the answer where the method has a fixpoint (0 otherwise).
    bound : float
        A proven bound on the answer's distance to the exact one (0: exact up to rounding).
    tried : tuple of str
        The algorithms tried before this one and given up (``auto`` falling back).
    """

    method: str
    algorithm: str
    iterations: int = 0
    converged: bool = True
    stopping_rule: str = EXACT
    residual: float = 0.0
    bound: float = 0.0
    tried: tuple[str, ...] = ()
