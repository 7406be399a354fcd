"""Switching points: how far a knob (or a transition direction) may move before the optimal
first-round strategy changes.

The strategy compared is the optimal first-round action (trigger 1) of every PwD state at the
first k a session decides with. From the nominal value the search steps outward, doubling the
step until the strategy changes or the range ends, then bisects the last step down to ``tol``.
Every point is an exact re-solve: by :mod:`rtplan.pwd.batch` on the structure of the nominal model
(laid out once per zero pattern), which :func:`first_round_strategy`, the generic path, checks
in the tests.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..mdp import backward_induction
from ..mdp.errors import ModelError
from ..model.family import with_knobs
from ..pwd.batch import Shape, shape_key, solve_models
from ..pwd.forms import compile_episodic


def first_round_strategy(model, reward_set: str, at_k: dict[str, int]) -> tuple[int, ...]:
    """The optimal first-round action id of every PwD state at its ``at_k``, trigger 1."""
    aug = compile_episodic(model, reward_set)
    sol = backward_induction(aug.mdp, aug.horizon)
    rows = sol.policy[0]
    return tuple(int(aug.mdp.row_action[rows[aug.state(s, at_k[st.name], 1)]])
                 for s, st in enumerate(model.states))


class StrategySolver:
    """:func:`first_round_strategy` for many models near one nominal model, each a compiled
    sweep on a shared :class:`~rtplan.pwd.batch.Shape` (one compile per zero pattern)."""

    def __init__(self, reward_set: str, at_k: dict[str, int]):
        self.reward_set, self.at_k = reward_set, at_k
        self._shapes: dict[tuple, Shape] = {}

    def __call__(self, model) -> tuple[int, ...]:
        key = shape_key(model)
        if key not in self._shapes:
            at_k = np.array([self.at_k[st.name] for st in model.states])
            self._shapes[key] = Shape.of_model(model, at_k)
        got = solve_models(self._shapes[key], [model], [self.reward_set], bounds=False)
        return tuple(int(a) for a in got.first_round[0])


@dataclass
class Interval:
    """Where the strategy stays the nominal one along one parameter."""

    name: str
    nominal: float
    low: float                    # the strategy is the nominal one on (low, high)
    high: float
    low_is_limit: bool            # True: no switch before the end of the searched range
    high_is_limit: bool
    below: dict[str, tuple[str, str]]   # state -> (nominal action, action that takes over)
    above: dict[str, tuple[str, str]]

    def as_dict(self) -> dict:
        """The fields by name."""
        return dataclasses.asdict(self)


def switching_interval(name: str, strategy_at, nominal: float, lower: float, upper: float,
                       tol: float, actions: tuple[str, ...], states: list[str]) -> Interval:
    """Search both sides of ``nominal`` within [lower, upper]; ``strategy_at(x)`` returns the
    strategy (a tuple of action ids), or None where x is not a valid model."""
    base = strategy_at(nominal)
    found: dict[int, tuple[float, bool, dict]] = {}
    for side, limit in ((-1, lower), (1, upper)):
        inside, outside = nominal, None
        step = max(tol, 0.02 * max(abs(limit - nominal), tol))
        while outside is None:
            x = nominal + side * step
            if side * (x - limit) >= 0:
                x = limit
            s = strategy_at(x)
            if s is None or s != base:
                outside = x
            else:
                inside = x
                if x == limit:
                    break
                step *= 2
        if outside is None:
            found[side] = (inside, True, {})
            continue
        while abs(outside - inside) > tol:
            mid = 0.5 * (inside + outside)
            s = strategy_at(mid)
            if s is not None and s == base:
                inside = mid
            else:
                outside = mid
        s = strategy_at(outside)
        changes = {} if s is None else {states[i]: (actions[base[i]], actions[s[i]])
                                        for i in range(len(base)) if s[i] != base[i]}
        found[side] = (0.5 * (inside + outside), s is None, changes)
    return Interval(name=name, nominal=nominal, low=found[-1][0], high=found[1][0],
                    low_is_limit=found[-1][1], high_is_limit=found[1][1], below=found[-1][2],
                    above=found[1][2])


def knob_intervals(model, reward_set: str, at_k: dict[str, int], knobs=None,
                   span: float = 3.0, tol: float = 1e-3, progress=None) -> list[Interval]:
    """For each knob: the interval around its value, within value +- span * max(1, |value|)."""

    solver = StrategySolver(reward_set, at_k)

    def strategy_for(knob):
        def at(x):
            try:
                return solver(with_knobs(model, {knob: x}))
            except (ValueError, ModelError):      # e.g. cut points out of order
                return None
        return at

    out = []
    for knob in (model.knobs if knobs is None else knobs):
        v = float(model.knobs[knob])
        scale = span * max(1.0, abs(v))
        out.append(switching_interval(knob, strategy_for(knob), v, v - scale, v + scale,
                                      tol * max(1.0, abs(v)), (*model.actions,),
                                      model.state_names))
        if progress:
            progress(1)
    return out


def direction_intervals(model, reward_set: str, at_k: dict[str, int], directions: list[dict],
                        tol: float = 1e-4, progress=None) -> list[Interval]:
    """For each direction (mass moved ``from`` -> ``to`` in the row of ``state`` and
    ``action``): the interval of the moved mass eps (feasible: no probability below 0)."""
    solver = StrategySolver(reward_set, at_k)
    out = []
    for d in directions:
        a = model.actions.index(d["action"])
        s = model.state_names.index(d["state"])
        i, j = model.state_names.index(d["from"]), model.state_names.index(d["to"])

        def at(eps, a=a, s=s, i=i, j=j):
            P = np.array(model.transitions)
            P[a, s, i] -= eps
            P[a, s, j] += eps
            if P[a, s, i] < 0 or P[a, s, j] < 0:
                return None
            P.setflags(write=False)
            return solver(dataclasses.replace(model, transitions=P))
        name = f"{d['action']} @ {d['state']}: {d['from']} -> {d['to']}"
        out.append(switching_interval(name, at, 0.0, -float(model.transitions[a, s, j]),
                                      float(model.transitions[a, s, i]), tol,
                                      (*model.actions,), model.state_names))
        if progress:
            progress(1)
    return out
