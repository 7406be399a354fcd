"""Cassandra's ``.pomdp`` format (pomdp-solve, SARSOP/APPL and others read it):
:func:`write_cassandra`.

::

    discount: 0.95
    values: reward
    states: 4
    actions: 2
    observations: 3
    start: 1.0 0.0 0.0 0.0
    T: 0 : 0 : 1 0.25          (action : state : next state  probability)
    O: * : 1 : 2 1.0           (any action : next state : observation  probability)
    R: 0 : 0 : * : * 1.5       (action : state : any next state : any observation  reward)

Every action is defined in every state: a state with fewer choices than the most takes its
first choice for the actions past its own (the choice is not the robot's there, so the
values are the same). Observations are deterministic, one per state. Numbers are written
with a digit on each side of the point, as the format asks.
"""

from __future__ import annotations

import numpy as np

from ..core import MDP


def _number(x: float) -> str:
    text = repr(float(x) + 0.0)
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa and mantissa not in ("inf", "-inf", "nan"):
        mantissa += ".0"
    return mantissa + (e + exponent if e else "")


def write_cassandra(mdp: MDP, observations: np.ndarray, reward: np.ndarray,
                    discount: float, comment: str = "") -> str:
    """The POMDP (``mdp`` with an observation id per state, the expected ``reward`` per row)
    as ``.pomdp`` text, from the MDP's initial state."""
    observations = np.asarray(observations)
    counts = np.diff(mdp.row_start)
    width = int(counts.max())
    n_obs = int(observations.max()) + 1
    start = np.zeros(mdp.n_states)
    start[mdp.initial] = 1.0
    out = [f"# {line}" for line in comment.splitlines()]
    out += [f"discount: {_number(discount)}", "values: reward", f"states: {mdp.n_states}",
            f"actions: {width}", f"observations: {n_obs}",
            "start: " + " ".join(_number(p) for p in start)]
    for s in range(mdp.n_states):
        first = mdp.row_start[s]
        for a in range(width):
            r = first + (a if a < counts[s] else 0)
            for e in range(mdp.indptr[r], mdp.indptr[r + 1]):
                out.append(f"T: {a} : {s} : {mdp.indices[e]} {_number(mdp.data[e])}")
            if reward[r] != 0:
                out.append(f"R: {a} : {s} : * : * {_number(reward[r])}")
    out += [f"O: * : {s} : {int(o)} 1.0" for s, o in enumerate(observations)]
    return "\n".join(out) + "\n"
