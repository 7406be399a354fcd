"""Reading the ``[kinds]`` section of a model file (:mod:`rtplan.model.kinds` says what it
means)."""

from __future__ import annotations

import numpy as np

from .fields import Fields, kind
from .kinds import NEXT, OPENINGS, TRIGGER, Kinds, whole_space
from .rewards import read_terms
from .space import NAME, Space
from .transitions import read_transitions

KEYS = ("names", "next", "first", "probabilities", "first_probabilities")
RESERVED = (*KEYS, *OPENINGS)     # what a kind may not be called


def read_kinds(f: Fields, section: dict, base: Space, actions: tuple[str, ...],
               change_to: int) -> tuple[Kinds, Space, np.ndarray, dict]:
    """``[kinds]``: the kinds, the whole space, the block-diagonal tables ``P[a, s, s']``
    over it, and each kind's extra reward section (raw, read once the rewards are)."""
    names = _names(f, section, base)
    f.only(section, {*KEYS, *names}, "kinds")
    next_kind = f.string(section, "next", "kinds.next", default="cycle")
    if next_kind not in NEXT:
        f.fail("kinds.next", f"must be one of {', '.join(NEXT)}, not {next_kind!r}")
    first_name = f.string(section, "first", "kinds.first", default=names[0])
    if first_name not in (*names, *OPENINGS):
        f.fail("kinds.first", f"{first_name!r} is not one of the kinds ({', '.join(names)}), "
               "\"robot\" or \"drawn\"")
    probabilities = None
    if next_kind == "drawn":
        probabilities = _distribution(f, section, "probabilities", names)
    elif "probabilities" in section and first_name != "drawn":
        f.fail("kinds.probabilities", "is for next = \"drawn\" or first = \"drawn\" only")
    opening = first_name if first_name in OPENINGS else None
    first_probabilities = None
    if opening == "drawn":
        key = "first_probabilities" if "first_probabilities" in section or \
            "probabilities" not in section else "probabilities"
        first_probabilities = _distribution(f, section, key, names)
    elif "first_probabilities" in section:
        f.fail("kinds.first_probabilities", "is for first = \"drawn\" only")
    space = whole_space(base, names)
    S, J = base.n_states, len(names)
    tables = np.zeros((len(actions), J * S, J * S))
    families, targets, extra = [], [], {}
    for j, name in enumerate(names):
        entry = f"kinds.{name}"
        own = f.table(section, name, entry)
        f.only(own, {"transitions", "change_to", "rewards"}, entry)
        if "transitions" not in own:
            f.fail(f"{entry}.transitions", "missing table (every kind has its own transitions)")
        P, family, knobs = read_transitions(
            f, f.table(own, "transitions", f"{entry}.transitions"), base, actions,
            f"{entry}.transitions")
        tables[:, j * S:(j + 1) * S, j * S:(j + 1) * S] = P
        families.append((family, tuple(knobs.items())))
        target = change_to
        if "change_to" in own:
            try:
                target = base.index(own["change_to"])
            except ValueError as exc:
                f.fail(f"{entry}.change_to", str(exc))
        targets.append(j * S + target)
        if "rewards" in own:
            extra[name] = f.table(own, "rewards", f"{entry}.rewards")
    change = np.array(targets)
    change.setflags(write=False)
    kinds = Kinds(names=names, next=next_kind,
                  first=0 if opening else names.index(first_name),
                  probabilities=probabilities, change_to=change, base=base,
                  families=tuple(families), opening=opening,
                  first_probabilities=first_probabilities)
    return kinds, space, tables, extra


def kind_rewards(f: Fields, extra: dict, kinds: Kinds, space: Space,
                 everyone: tuple[str, ...], sets: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Per reward set, the explicit table that the kinds' own reward terms add: each kind's
    terms on the states of that kind, zero elsewhere."""
    on = kinds.of_states(kinds.base.n_states)
    added = {reward_set: np.zeros((len(everyone), space.n_states)) for reward_set in sets}
    for name, section in extra.items():
        j = kinds.names.index(name)
        entry = f"kinds.{name}.rewards"
        terms = read_terms(f, section, space, everyone, entry)
        named = [s for s in (*terms.per_action, *terms.tables) if s not in sets]
        if named:
            f.fail(entry, f"names the reward set {named[0]!r}, which the model's [rewards] "
                   f"does not define (it has {', '.join(sets)})")
        for reward_set in sets:     # its per-level terms in every set, the others in theirs
            added[reward_set] += np.where(on[None, :] == j,
                                          terms.table(space, reward_set, len(everyone)), 0.0)
    return added


def _distribution(f: Fields, section: dict, key: str, names: tuple[str, ...]) -> np.ndarray:
    """A probability per kind, ``{kind = p, ...}``, summing to 1."""
    table = f.table(section, key, f"kinds.{key}")
    p = f.labelled(table, names, f"kinds.{key}")
    f.check_distribution(p, f"kinds.{key}")
    p.setflags(write=False)
    return p


def _names(f: Fields, section: dict, base: Space) -> tuple[str, ...]:
    raw = section.get("names")
    if not isinstance(raw, list) or not raw:
        f.fail("kinds.names", "missing key" if raw is None else
               f"must be a non-empty array of kind names, not {kind(raw)}")
    names: list[str] = []
    for i, name in enumerate(raw):
        if not isinstance(name, str) or not NAME.match(name) or name in RESERVED:
            f.fail(f"kinds.names[{i}]", f"{name!r} cannot name a kind (a word of letters, "
                   f"digits and _, starting with a letter; not {', '.join(RESERVED)})")
        if name in names:
            f.fail(f"kinds.names[{i}]", f"kind {name!r} is listed twice")
        names.append(name)
    if any(x.name == TRIGGER for x in base.factors):
        f.fail("kinds", f"the kinds make a factor {TRIGGER!r}, which the model already has")
    return tuple(names)
