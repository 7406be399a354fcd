"""Random models for the property tests, and a few shared builders."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import MappingProxyType

import numpy as np

from rtplan import load_model
from rtplan.mdp import MDP
from rtplan.model import EpisodeSettings
from rtplan.model.rewards import RewardTerms

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = ROOT / "models" / "yuan2021.toml"


def random_rows(rng: np.random.Generator, shape: tuple, n: int, sparsity: float) -> np.ndarray:
    """Random probability rows over n outcomes; each entry is zero with prob. ``sparsity``
    (one entry always kept)."""
    p = rng.dirichlet(np.ones(n) * 0.7, size=shape)
    if sparsity:
        keep = rng.random(p.shape) >= sparsity
        keep[..., 0] |= ~keep.any(axis=-1)
        p = np.where(keep, p, 0.0)
        p /= p.sum(axis=-1, keepdims=True)
    return p


def paper_rewards(emotion, confusion, relevance: dict) -> RewardTerms:
    """The reward terms of the paper's shape: emotion and confusion per level, relevance per
    action and level in each set of ``relevance`` (set -> (n_actions + 1, 3))."""
    arrays = [np.asarray(emotion, float), np.asarray(confusion, float),
              *(np.asarray(t, float) for t in relevance.values())]
    for a in arrays:
        a.setflags(write=False)
    return RewardTerms(
        per_level=MappingProxyType({"emotion": arrays[0], "confusion": arrays[1]}),
        per_action=MappingProxyType({name: MappingProxyType({"relevance": table})
                                     for name, table in zip(relevance, arrays[2:],
                                                            strict=True)}),
        tables=MappingProxyType({}), sets=tuple(relevance))


def relevance_of(model) -> dict:
    """Per reward set, the relevance term of a model of the paper's shape."""
    return {name: t["relevance"] for name, t in model.reward_terms.per_action.items()}


def random_pwd_model(seed: int, max_rounds: int = 8, max_triggers: int = 3,
                     choice_after: int = 2, gamma: float = 0.9, sparsity: float = 0.5,
                     stop_reward: float = 0.0):
    """The bundled model with random tables, choice probabilities, rewards and episode."""
    rng = np.random.default_rng(seed)
    base = load_model(BUNDLED)
    S, A = base.n_states, base.n_actions
    transitions = random_rows(rng, (A, S), S, sparsity)
    choice = random_rows(rng, (S,), 3, 0.2)
    relevance = {name: np.round(rng.normal(0, 3, size=(A + 1, 3)), 2)
                 for name in base.reward_sets}
    for a in (transitions, choice):
        a.setflags(write=False)
    emotion, confusion = np.round(rng.normal(0, 2, 3), 2), np.round(rng.normal(0, 2, 2), 2)
    return dataclasses.replace(
        base, name=f"random-{seed}", transitions=transitions, choice=choice,
        reward_terms=paper_rewards(emotion, confusion, relevance), stop_reward=stop_reward,
        episode=EpisodeSettings(max_rounds, max_triggers, choice_after, gamma),
        family=None, knobs=MappingProxyType({}))


def random_mdp(seed: int, n: int, m: int, gamma: float, single_action_share: float = 0.3,
               sparsity: float = 0.4):
    """A random MDP (dense P[s, a, s'], R[s, a], availability mask) with some states that
    have a single action. Returns (MDP, P, R, available)."""
    rng = np.random.default_rng(seed)
    P = random_rows(rng, (n, m), n, sparsity)
    R = rng.normal(0, 1, size=(n, m))
    available = rng.random((n, m)) < 0.7
    available[:, 0] = True
    single = rng.random(n) < single_action_share
    available[single, 1:] = False
    return MDP.from_dense(P, R, gamma, available=available), P, R, available


def storm_mdp(mdp: MDP, rows: np.ndarray | None = None, labels=("init", "stopped")):
    """The MDP built explicitly through stormpy's API (row groups = states), with a reward
    model "r" per choice; with ``rows`` only those choices (one per state: the chain of a
    strategy)."""
    from stormpy import datastructures as ds
    from stormpy import models as sm
    if rows is not None:
        sub = mdp.select_rows(rows)
        row_start = np.arange(mdp.n_states + 1)
        indptr, indices, data, reward = sub.indptr, sub.indices, sub.data, sub.reward
    else:
        row_start, indptr, indices, data = mdp.row_start, mdp.indptr, mdp.indices, mdp.data
        reward = mdp.reward
    n_rows = indptr.size - 1
    entry_row = np.repeat(np.arange(n_rows), np.diff(indptr))
    builder = ds.SparseMatrixBuilder[float](
        rows=n_rows, columns=mdp.n_states, entries=indices.size, force_dimensions=True,
        has_custom_row_grouping=True, row_groups=mdp.n_states)
    builder.add_next_values(entry_row.tolist(), indices.tolist(), data.tolist(),
                            row_start[:-1].tolist())
    labelling = sm.StateLabeling(mdp.n_states)
    marks = dict(mdp.labels)
    marks["init"] = np.arange(mdp.n_states) == mdp.initial
    for name in labels:
        labelling.add_label(name)
        for s in np.flatnonzero(marks[name]):
            labelling.add_label_to_state(name, int(s))
    rewards = sm.SparseRewardModel[float](optional_state_action_reward_vector=reward.tolist())
    return sm.SparseMdp[float](sm.SparseModelComponents[float](
        transition_matrix=builder.build(), state_labeling=labelling, reward_models={"r": rewards}))


def storm_environment():
    """Storm's sound solvers at precision 1e-10: an oracle whose error is bounded (its default
    engine stops at a relative change of 1e-6, which is not a bound on its error)."""
    import stormpy
    env = stormpy.environments.sound()
    solver = env.solver()
    solver.min_max().precision = stormpy.Rational(1e-10)
    solver.native().precision = stormpy.Rational(1e-10)
    return env


def storm_value(model, query: str, state: int | None = None) -> float:
    import stormpy
    prop = stormpy.parse_properties(query)[0]
    result = stormpy.model_checking(model, prop, environment=storm_environment())
    return result.get_value(model.initial_states[0] if state is None else state)


def storm_prism_values(path, queries) -> list[float]:
    """Storm's value at the initial state of each query, on the PRISM program ``path`` built
    whole (every variable's range, as rtplan's export declares it)."""
    import stormpy
    program = stormpy.parse_prism_program(str(path))
    built = stormpy.build_model(program, options=stormpy.BuilderOptions(build_full=True))
    env = storm_environment()
    return [stormpy.model_checking(built, stormpy.parse_properties(q, program)[0],
                                   environment=env).get_value(built.initial_states[0])
            for q in queries]


def storm_drn_values(path, queries) -> list[float]:
    """Storm's value at the initial state of each query, on the DRN file ``path``."""
    import stormpy
    model = stormpy.build_model_from_drn(str(path))
    out = []
    env = storm_environment()
    for q in queries:
        result = stormpy.model_checking(model, stormpy.parse_properties(q)[0], environment=env)
        out.append(result.get_value(model.initial_states[0]))
    return out


def random_factor_model_text(seed: int, max_states: int = 40, max_rounds: int = 5,
                             csv_path: Path | None = None, max_triggers: int = 2) -> str:
    """A model file of a random shape: 1-5 factors of 2-4 levels (at most ``max_states``
    states), a random subset of their product, random rules, a clinician rule, 2-4 actions,
    reward terms of every kind (per level, per action, an explicit table) in two sets, random
    sparse transitions (explicit rows, or a CSV file at ``csv_path``) and choice probabilities
    per state. The same seed gives the same text."""
    import itertools
    rng = np.random.default_rng(seed)
    while True:
        sizes = rng.integers(2, 5, size=rng.integers(1, 6))
        if np.prod(sizes) <= max_states:
            break
    factors = [(f"f{i}", [f"L{j}" for j in range(n)]) for i, n in enumerate(sizes)]
    product = ["-".join(c) for c in itertools.product(*(levels for _, levels in factors))]
    keep = rng.random(len(product)) < 0.8
    keep[rng.integers(len(product))] = True
    if keep.sum() < 2:
        keep[:2] = True
    states = [s for s, k in zip(product, keep, strict=True) if k]
    order = [states[i] for i in rng.permutation(len(states))]   # any order
    initial, change_to = order[0], order[int(rng.integers(len(order)))]
    actions = [f"a{i}" for i in range(int(rng.integers(2, 5)))]
    q = lambda s: f'"{s}"'  # noqa: E731

    def condition() -> str:
        name, levels = factors[int(rng.integers(len(factors)))]
        picked = [lv for lv in levels if rng.random() < 0.5] or [levels[0]]
        text = f"{name} in {{{', '.join(picked)}}}"
        if len(factors) > 1 and rng.random() < 0.5:
            other, other_levels = factors[int(rng.integers(len(factors)))]
            join = "and" if rng.random() < 0.5 else "or"
            text = f"({text}) {join} not {other} = {other_levels[-1]}"
        return text

    lines = ["[model]", f'name = "random-shape-{seed}"', "", "[space]",
             "factors = {" + ", ".join(f"{n} = [{', '.join(map(q, lv))}]"
                                       for n, lv in factors) + "}",
             f"states = [{', '.join(map(q, order))}]", f"initial = {q(initial)}",
             f"change_to = {q(change_to)}", f"actions = [{', '.join(map(q, actions))}]",
             'forced_action = "choice"', "", "[rules]", f"bad = {q(condition())}",
             f"good = {q(condition())}",
             f"listed = [{', '.join(map(q, order[:max(1, len(order) // 3)]))}]",
             f"clinician = [{{when = {q(condition())}, do = {q(actions[-1])}}}, "
             f"{{when = \"bad\", do = {q(actions[0])}}}, {{do = {q(actions[1])}}}]", ""]
    n = len(order)
    P = random_rows(rng, (len(actions), n), n, 0.5)
    if csv_path is not None:
        rows = ["action,state,next_state,prob"]
        rows += [f"{a},{order[s]},{order[t]},{float(P[i, s, t])!r}" for i, a in enumerate(actions)
                 for s in range(n) for t in range(n) if P[i, s, t] > 0]
        csv_path.write_text("\n".join(rows) + "\n")
        lines += ["[transitions]", f"csv = {q(csv_path.name)}", ""]
    else:
        for i, a in enumerate(actions):
            lines.append(f"[transitions.table.{a}]")
            lines += [f"{q(order[s])} = [{', '.join(repr(float(p)) for p in P[i, s])}]"
                      for s in range(n)]
            lines.append("")
    choice = random_rows(rng, (n,), 3, 0.2)
    lines.append("[choice.per_state]")
    lines += [f"{q(order[s])} = {{stop = {float(choice[s, 0])!r}, continue = "
              f"{float(choice[s, 1])!r}, change = {float(choice[s, 2])!r}}}" for s in range(n)]
    first, *rest = factors
    number = lambda: repr(float(np.round(rng.normal(0, 2), 2)))  # noqa: E731
    lines += ["", "[rewards]", f"stop_reward = {number()}", 'default = "A"', "",
              f"[rewards.{first[0]}]", *(f"{lv} = {number()}" for lv in first[1]), ""]
    for name, levels in [first, *rest[:1]]:
        lines.append(f"[rewards.{name}.A]")
        lines += [f"{a} = {{{', '.join(f'{lv} = {number()}' for lv in levels)}}}"
                  for a in actions[:1]]
        lines += [f"other = {{{', '.join(f'{lv} = {number()}' for lv in levels)}}}", ""]
    lines += ["[rewards.table.B]", f"choice = [{', '.join(number() for _ in order)}]",
              f"other = [{', '.join(number() for _ in order)}]", "",
              "[episode]", f"max_rounds = {max_rounds}", f"max_triggers = {max_triggers}",
              f"choice_after = {int(rng.integers(1, 3))}", "gamma = 0.9", ""]
    return "\n".join(lines)


def random_kinds_model_text(seed: int, n_kinds: int, next_kind: str, max_states: int = 12,
                            max_rounds: int = 5, same: bool = False,
                            max_triggers: int = 2, first: str | None = None) -> str:
    """A random-shape model (:func:`random_factor_model_text`) whose transitions are given per
    trigger kind: ``n_kinds`` kinds, the next one by ``next_kind`` (cycle or drawn), the first
    ``first`` (a random kind by default; "robot" or "drawn" with random probabilities), each with
    its own tables (or, with ``same``, the same tables, change state and rewards for all), its
    own state after a change and, for the last kind, reward terms of its own."""
    import re
    rng = np.random.default_rng(seed + 7919)
    base = random_factor_model_text(seed, max_states=max_states, max_rounds=max_rounds,
                                    max_triggers=max_triggers)
    head, rest = base.split("[transitions.table.", 1)
    tail = rest[rest.index("[choice.per_state]"):]
    actions = re.search(r"^actions = \[(.*)\]$", head, re.M)[1].replace('"', "").split(", ")
    states = re.search(r"^states = \[(.*)\]$", head, re.M)[1].replace('"', "").split(", ")
    kinds = [f"k{j}" for j in range(n_kinds)]
    q = lambda s: f'"{s}"'  # noqa: E731
    n = len(states)
    P_same = random_rows(rng, (len(actions), n), n, 0.4)      # first: the same for any kinds
    given = kinds[int(rng.integers(n_kinds))] if not same else kinds[0]
    lines = ["[kinds]", f"names = [{', '.join(map(q, kinds))}]", f"next = {q(next_kind)}",
             f"first = {q(first or given)}"]
    # the first kind's draw from a stream of its own: the tables are the same whatever first is
    for key, wanted, draws in (("probabilities", next_kind, rng),
                               ("first_probabilities", first, np.random.default_rng(seed + 1))):
        if wanted == "drawn":
            p = random_rows(draws, (), n_kinds, 0.0)
            lines.append(f"{key} = {{" + ", ".join(f"{k} = {float(x)!r}"
                                                   for k, x in zip(kinds, p)) + "}")
    lines.append("")
    for j, k in enumerate(kinds):
        P = P_same if same else random_rows(rng, (len(actions), n), n, 0.4)
        if not same:
            lines += [f"[kinds.{k}]", f"change_to = {q(states[int(rng.integers(n))])}", ""]
        for i, a in enumerate(actions):
            lines.append(f"[kinds.{k}.transitions.table.{a}]")
            lines += [f"{q(states[s])} = [{', '.join(repr(float(x)) for x in P[i, s])}]"
                      for s in range(n)]
            lines.append("")
        if not same and j == n_kinds - 1:
            first = re.search(r"^\[rewards\.(f0)\]$", tail, re.M)[1]
            levels = re.search(rf"^factors = .*?{first} = \[(.*?)\]", head, re.M)[1]
            levels = levels.replace('"', "").split(", ")
            terms = ", ".join(f"{lv} = {float(rng.normal()):.3f}" for lv in levels)
            lines += [f"[kinds.{k}.rewards]", f"{first} = {{{terms}}}", ""]
    # the change state is the kinds'; the choice rows are over the whole space, so constant
    head = re.sub(r"^change_to = .*$\n", "", head, flags=re.M)
    tail = re.sub(r"\[choice\.per_state\]\n(?:.*\n)*?\n", "[choice]\nstop = 0.25\ncontinue = 0.45\n"
                  "change = 0.3\n\n", tail, count=1)
    tail = re.sub(r"^\[rewards\.table\.B\]\n(?:.*\n)*?\n", "", tail, flags=re.M)
    return head + "\n".join(lines) + "\n" + tail


def simulated_fit(folder: Path, model_path: Path, sessions: int, seed: int):
    """``rtplan simulate`` (the random strategy) then ``rtplan fit`` with prior strength 0, as
    a user runs them: the fitted model, and per (action, state) row how often it was seen."""
    from rtplan.cli.main import main
    log, fitted = folder / "log.csv", folder / "fitted.toml"
    assert main(["simulate", "--model", str(model_path), "--policy", "random", "--sessions",
                 str(sessions), "--seed", str(seed), "-o", str(log), "--quiet"]) == 0
    assert main(["fit", str(log), "--model", str(model_path), "--prior-strength", "0", "-o",
                 str(fitted), "--quiet"]) == 0
    fit = load_model(fitted)
    return fit, fit.posterior.counts.sum(-1)


def recovered_within(model, fit, counts: np.ndarray, at_least: int, se: float = 5.0) -> bool:
    """Whether every entry of every row seen ``at_least`` times is within ``se`` standard
    errors sqrt(p(1-p)/n) of the true table (plus 1e-9)."""
    often = counts >= at_least
    p, p_hat, n = model.transitions[often], fit.transitions[often], counts[often][:, None]
    return bool(np.all(np.abs(p_hat - p) <= se * np.sqrt(p * (1 - p) / n) + 1e-9))


def storm_on_both_exports(model_path: Path, folder: Path, queries) -> tuple[list, list]:
    """``rtplan export`` of the model file to DRN and PRISM, as a user runs it, and Storm's
    value of each query on each export: (drn values, prism values)."""
    from rtplan.cli.main import main
    drn, prism = folder / "m.drn", folder / "m.prism"
    for fmt, out in (("drn", drn), ("prism", prism)):
        assert main(["export", "--model", str(model_path), "--format", fmt, "-o", str(out),
                     "--quiet"]) == 0
    return storm_drn_values(drn, queries), storm_prism_values(prism, queries)


def every_subcommand(model_path: Path, out: Path, capsys, check: tuple[str, ...] = ()) -> None:
    """Each subcommand once on the model file (small sizes), each must exit 0; ``check``: the
    properties ``rtplan check`` is given."""
    from rtplan.cli.main import main
    m = ["--model", str(model_path), "--quiet"]
    out.mkdir()
    runs = [["solve"], ["solve", "--method", "lp"], ["solve", "--form", "stationary"],
            ["solve", "--constraint", 'P<=0.9 [F "stopped"]'],
            ["check", *check],
            ["check", "--policy", "clinician-rule", 'P=? [F "stopped"]'],
            ["export", "-o", str(out / "m.drn")],
            ["export", "--format", "prism", "-o", str(out / "m.prism")],
            ["export", "--format", "json", "-o", str(out / "m.json")],
            ["pareto", "--out", str(out / "pf")],
            ["simulate", "--sessions", "200", "--seed", "1", "-o", str(out / "log.csv")],
            ["fit", str(out / "log.csv"), "-o", str(out / "fit.toml")],
            ["study", "--sessions", "20", "--replicates", "2"],
            ["model", "show"], ["model", "explicit", "-o", str(out / "x.toml")],
            ["compare-ql", "--epochs", "3", "--seeds", "1", "--out", str(out / "cq")],
            ["sensitivity", "--samples", "10", "--out", str(out / "sens")]]
    for argv in runs:
        code = main([*argv, *m] if argv[0] != "model" else [*argv, *m[:2]])
        err = capsys.readouterr().err
        assert code == 0, (argv, err)


def assert_kernel_is_unrolled(model, queries, reward_set: str = "A") -> None:
    """Each query on the episodic form's round kernel equals the engine's checker on the
    unrolled export, to 1e-9."""
    import pytest

    from rtplan.checking.kernel import check_kernel, kernel_model
    from rtplan.mdp.props.check import check
    from rtplan.mdp.props.parse import parse_property
    from rtplan.pwd.exported import explicit_model
    kernel, explicit = kernel_model(model, reward_set), explicit_model(model)
    for q in queries:
        assert check_kernel(kernel, parse_property(q)).value == \
            pytest.approx(check(explicit, parse_property(q)).value, abs=1e-9), q
