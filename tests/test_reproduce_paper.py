"""analyses/reproduce_paper.py: the per-seed fact table and the templated sentences of
summary.md are computed from the runs and the optimum they describe."""

import dataclasses
import importlib.util

import numpy as np
import pytest
from helpers import BUNDLED, ROOT, paper_rewards, relevance_of

from rtplan import load_model
from rtplan.paper.fidelity import paper_facts
from rtplan.ql.compare import compare
from rtplan.ql.protocol import ProtocolSettings

SETTINGS = ProtocolSettings(epochs=40, last_n=200)


def script():
    spec = importlib.util.spec_from_file_location("reproduce_paper",
                                                  ROOT / "analyses" / "reproduce_paper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def by_reward():
    model = load_model(BUNDLED)
    return {r: compare(model, r, ("revised",), (0, 1, 2), SETTINGS, threads=1)
            for r in ("R1", "R2")}


def test_the_fact_table_counts_each_seeds_own_strategy(by_reward):
    lines, shares, _ = script().fact_table(by_reward, [0, 1, 2])
    model = by_reward["R1"].model
    facts = paper_facts(model)
    # an independent count: each seed's pi*' read straight from its run
    for i in range(3):
        met = 0
        for _, reward, state, action in facts:
            c = by_reward[reward]
            s = model.state_names.index(state)
            k = c.optimum.decision_k()[state]
            met += model.actions[c.runs["revised"][i].best.policy[s, k]] == action
        assert shares[i] == pytest.approx(met / len(facts))
        column = [row.split(" | ")[5 + i].strip() for row in lines[2:-1]]
        assert column.count("✓") == met
    assert lines[-1].count(f"/{len(facts)}") == 3


def test_the_dependence_sentence_is_computed(by_reward):
    """On a model whose optimum cannot depend on k, the round or the trigger (one action
    everywhere but one, which every strategy must take) the sentence says so; on the bundled
    model it names only what the optimum really depends on."""
    mod = script()
    model = by_reward["R1"].model
    # every action has the same rows and rewards: each strategy is optimal, the solver's
    # ties go to the first action, so the first-round action is the same everywhere
    same = np.repeat(model.transitions[:1], model.n_actions, axis=0)
    rel = {n: np.repeat(t[:1], len(t), axis=0) for n, t in relevance_of(model).items()}
    terms = model.reward_terms
    flat = dataclasses.replace(model, transitions=same,
                               reward_terms=paper_rewards(terms.per_level["emotion"],
                                                          terms.per_level["confusion"], rel),
                               episode=dataclasses.replace(model.episode, max_rounds=6))
    flat_c = compare(flat, "R1", ("revised",), (0,), SETTINGS, threads=1)
    assert mod.optimum_depends_on(flat_c.optimum) == []
    assert "depends on the PwD state alone" in mod.depends_sentence(flat_c.optimum)
    names = mod.optimum_depends_on(by_reward["R2"].optimum)
    sentence = mod.depends_sentence(by_reward["R2"].optimum)
    for name in ("the bad-moment run", "the round", "the trigger"):
        assert (name in sentence) == (name in names)

