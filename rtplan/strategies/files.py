"""Strategies as JSON files: what ``solve --exact --policy-out`` writes and ``check --policy
FILE`` reads.

Stationary (over the PwD state and the run k of bad moments)::

    {"format": "rtplan-strategy", "version": 1, "model": "yuan2021",
     "kind": "stationary", "policy": {"NR-Neu-No": {"0": "easy", "1": "easy"}, ...}}

Time-dependent (the episodic optimum: the action in round t, PwD state, k and trigger m)::

    {"format": "rtplan-strategy", "version": 1, "model": "yuan2021", "kind": "time-dependent",
     "rounds": [{"NR-Neu-No": {"0": {"1": "easy", "2": "easy", ...}, ...}, ...}, ...]}

Every PwD state and every k below ``choice_after`` (and, time-dependent, every round and
trigger) must be given, with a learnable action of the model; anything else is a one-line
:class:`~rtplan.mdp.errors.ModelError` naming the file and the entry. The forced choice is taken
wherever it is due, as always. Where the robot chooses the trigger kind it offers with the
choice, ``offers`` (stationary: ``{state: offer}``; time-dependent: one ``{state: {m: offer}}``
per round) says which (an offer is ``<forced action>_<kind>``); without it, the first kind.
Where the robot chooses the first trigger's kind, ``"first": kind`` says which (default: the
first kind); its first prompt is the strategy's in that kind's initial state.
"""

from __future__ import annotations

from pathlib import Path
from typing import NoReturn

import numpy as np

from ..mdp.errors import ModelError
from ..pwd.forms import CompiledModel, EpisodicModel

FORMAT, VERSION = "rtplan-strategy", 1


def strategy_data(aug: CompiledModel, rows: np.ndarray) -> dict:
    """The strategy ``rows`` (kernel rows per state, or per round and state) as JSON data."""
    mdp, model, K = aug.mdp, aug.model, aug.choice_after
    names = mdp.action_names

    def action(r, x) -> str:
        return names[mdp.row_action[r[x]]]

    data: dict = {"format": FORMAT, "version": VERSION, "model": model.name}
    opening = aug.opening
    if opening is not None and not opening.drawn:
        assert model.kinds is not None
        row = (rows if rows.ndim == 1 else rows[0])[opening.state]
        chosen = opening.kind_chosen()[mdp.row_action[row] - opening.first_action]
        data["first"] = model.kinds.names[chosen]
    if rows.ndim == 1:
        data["kind"] = "stationary"
        data["policy"] = {st.name: {str(k): action(rows, aug.state(s, k)) for k in range(K)}
                          for s, st in enumerate(model.states)}
        if len(model.offers) > 1:
            data["offers"] = {st.name: action(rows, aug.state(s, K))
                              for s, st in enumerate(model.states)}
        return data
    assert isinstance(aug, EpisodicModel)
    M = model.episode.max_triggers
    data["kind"] = "time-dependent"
    data["rounds"] = [{st.name: {str(k): {str(m): action(rows[t], aug.state(s, k, m))
                                          for m in range(1, M + 1)} for k in range(K)}
                       for s, st in enumerate(model.states)} for t in range(aug.horizon)]
    if len(model.offers) > 1:
        data["offers"] = [{st.name: {str(m): action(rows[t], aug.state(s, K, m))
                                     for m in range(1, M + 1)}
                           for s, st in enumerate(model.states)} for t in range(aug.horizon)]
    return data


def read_strategy(path: str | Path, aug: CompiledModel) -> np.ndarray:
    """The strategy in the file as kernel rows of ``aug`` (per state, or per round and state
    for a time-dependent one on the episodic form)."""
    from ..mdp.io.text import read_format
    from .rows import strategy_rows
    source = str(path)

    def fail(entry: str, fault: str) -> NoReturn:
        raise ModelError(source, entry, fault)

    data = read_format(path, FORMAT, VERSION, " nor a controller file (\"rtplan-controller\")")
    model, K = aug.model, aug.choice_after
    ids = {a: i for i, a in enumerate(model.actions)}

    def table(entry: str, per_state) -> np.ndarray:
        """(S, K) action ids from {state: {k: action}}."""
        if not isinstance(per_state, dict):
            fail(entry, "must be an object {state: {k: action}}")
        unknown = sorted(set(per_state) - set(model.state_names))
        if unknown:
            fail(f"{entry}.{unknown[0]}", "is not a PwD state")
        out = np.zeros((model.n_states, K), dtype=np.int64)
        for s, name in enumerate(model.state_names):
            by_k = per_state.get(name)
            if not isinstance(by_k, dict):
                fail(f"{entry}.{name}", "missing, or not an object {k: action}")
            for k in range(K):
                a = by_k.get(str(k))
                if a not in ids:
                    fail(f"{entry}.{name}.{k}", f"{a!r} is not a learnable action "
                         f"({', '.join(model.actions)})" if a is not None else "missing")
                out[s, k] = ids[a]
        return out

    offer_ids = {o: i for i, o in enumerate(model.offers)}

    def offers(entry: str, per_state) -> np.ndarray:
        """Offer ids per PwD state from {state: offer}."""
        if not isinstance(per_state, dict):
            fail(entry, "must be an object {state: offer}")
        unknown = sorted(set(per_state) - set(model.state_names))
        if unknown:
            fail(f"{entry}.{unknown[0]}", "is not a PwD state")
        out = np.zeros(model.n_states, dtype=np.int64)
        for s, name in enumerate(model.state_names):
            o = per_state.get(name, model.offers[0])
            if o not in offer_ids:
                fail(f"{entry}.{name}", f"{o!r} is not an offer ({', '.join(model.offers)})")
            out[s] = offer_ids[o]
        return out

    if "offers" in data and len(model.offers) == 1:
        fail("offers", f"model {model.name!r} offers no choice of trigger kind")
    first = None
    opening = aug.opening
    if "first" in data:
        kinds = model.kinds
        if opening is None or opening.drawn or kinds is None:
            fail("first", f"model {model.name!r}: the robot does not choose the first kind")
        if data["first"] not in kinds.names:
            fail("first", f"{data['first']!r} is not a kind ({', '.join(kinds.names)})")
        first = kinds.names.index(data["first"])
    kind = data.get("kind")
    if kind == "stationary":
        return strategy_rows(aug, table("policy", data.get("policy")),
                             offers("offers", data["offers"]) if "offers" in data else None,
                             first)
    if kind != "time-dependent":
        fail("kind", "must be \"stationary\" or \"time-dependent\"")
    if not isinstance(aug, EpisodicModel):
        fail("kind", "a time-dependent strategy applies to the episodic form")
    rounds = data.get("rounds")
    if not isinstance(rounds, list) or len(rounds) != aug.horizon:
        fail("rounds", f"must list the {aug.horizon} rounds of a session")
    M = model.episode.max_triggers
    rows = np.empty((aug.horizon, aug.n_states), dtype=np.int64)
    for t, per_state in enumerate(rounds):
        per_m = np.zeros((M, model.n_states, K), dtype=np.int64)
        if not isinstance(per_state, dict):
            fail(f"rounds[{t}]", "must be an object {state: {k: {m: action}}}")
        for m in range(1, M + 1):
            per_m[m - 1] = table(f"rounds[{t}]", {
                name: {k: (v.get(str(m)) if isinstance(v, dict) else None)
                       for k, v in (by_k.items() if isinstance(by_k, dict) else [])}
                for name, by_k in per_state.items()})
        actions = np.full(aug.n_states, -1)
        deciding = (aug.pwd >= 0) & (aug.k < K)
        actions[deciding] = per_m[aug.m[deciding] - 1, aug.pwd[deciding], aug.k[deciding]]
        if "offers" in data:
            given = data["offers"]
            if not isinstance(given, list) or len(given) != aug.horizon:
                fail("offers", f"must list the {aug.horizon} rounds of a session")
            per_round = given[t] if isinstance(given[t], dict) else {}
            forced = (aug.pwd >= 0) & (aug.k == K)
            for m in range(1, M + 1):
                chosen = offers(f"offers[{t}]", {
                    name: (v.get(str(m), model.offers[0]) if isinstance(v, dict) else v)
                    for name, v in per_round.items()})
                here = forced & (aug.m == m)
                actions[here] = model.n_actions + chosen[aug.pwd[here]]
        if opening is not None:     # the session's first round: round 0's actions at the starts
            at_start = per_m[0, aug.pwd[opening.starts], 0]
            row = opening.rows_for(at_start[None], None if opening.drawn else [first or 0])[0]
            actions[opening.state] = opening.first_action + row
        rows[t] = aug.mdp.policy_rows(actions)
    return rows
