"""Parametric families: named knobs -> transition tables ``P[a, s, s']``.

``yuan2021`` reconstructs the PwD of Yuan et al. (2021), Section 2, whose tables (its
"Appendix I") are not in the paper. Given the current PwD state s = (rel, emo, conf) and the
robot's action a, the next state's three parts are drawn independently:

* relevance, ordered NR < IR < RR, by an ordered logit with latent drive
  ``z_rel = rel_<a> + rel_carry*(rel-1) - rel_negative*[emo=Neg] - rel_confused*[conf=Yes]
  + rel_comfort_bad*[a=comfort and bad(s)] + rel_clarify*[a in {repeat, explain} and conf=Yes]``,
  ``P(rel' >= IR) = sigmoid(z_rel - rel_cut_ir)``, ``P(rel' = RR) = sigmoid(z_rel - rel_cut_rr)``;
* emotion, ordered Neg < Neu < Pos, likewise with
  ``z_emo = emo_<a> + emo_carry*emo - emo_confused*[conf=Yes]
  + emo_comfort_bad*[a=comfort and bad(s)] + emo_clarify*[a in {repeat, explain} and conf=Yes]``
  and cuts ``emo_cut_neu < emo_cut_pos``;
* confusion by a logit: ``logit P(conf'=Yes) = conf_<a> + conf_carry*conf
  - conf_clarify*[a in {repeat, explain} and conf=Yes]``;
* explaining to a confused PwD who gave no response adds ``rel_explain_nr`` to ``z_rel``
  (an explanation restates what was not understood; a repetition only says it again);
* persistence: under a prompt a (easy, moderate, difficult) the whole state stays as it is
  with probability ``stay_<a>``, and is drawn as above otherwise:
  ``P = (1 - stay_<a>) P_drawn + stay_<a> I``. The paper's Table 2 shows such runs (eleven
  rounds in RR-Neu-No under easy prompts, seven in RR-Pos-No under moderate ones).

The knobs added later (``rel_explain_nr`` and the ``stay_<a>``) default to 0, where the family
is what it was before them: a model file that leaves them out means that.

A larger drive shifts the whole distribution up (first-order stochastic dominance), so each of
Section 2's qualitative statements is a sign or order condition on the knobs; the tests check
them on the compiled tables, state by state.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .pwd_model import PwdModel
from .space import Space, paper_factors


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


PROMPTS = ("easy", "moderate", "difficult")


class Yuan2021:
    """The ``yuan2021`` family: ``ACTIONS`` it defines, ``KNOBS`` (name -> meaning), and
    :meth:`tables`."""

    ACTIONS = ("easy", "moderate", "difficult", "repeat", "explain", "comfort")
    KNOBS = {
        **{f"rel_{a}": f"drive of action {a} towards a relevant response" for a in ACTIONS},
        "rel_cut_ir": "ordered-logit cut between NR and IR",
        "rel_cut_rr": "ordered-logit cut between IR and RR",
        "rel_carry": "how much the current relevance carries over",
        "rel_negative": "drop of the relevance drive in negative emotion",
        "rel_confused": "drop of the relevance drive when confused",
        "rel_comfort_bad": "gain of the relevance drive when comforting in a bad moment",
        "rel_clarify": "gain of the relevance drive when repeating/explaining to a confused PwD",
        **{f"emo_{a}": f"drive of action {a} towards positive emotion" for a in ACTIONS},
        "emo_cut_neu": "ordered-logit cut between Neg and Neu",
        "emo_cut_pos": "ordered-logit cut between Neu and Pos",
        "emo_carry": "how much the current emotion carries over",
        "emo_confused": "drop of the emotion drive when confused",
        "emo_comfort_bad": "gain of the emotion drive when comforting in a bad moment",
        "emo_clarify": "gain of the emotion drive when repeating/explaining to a confused PwD",
        **{f"conf_{a}": f"confusion logit after action {a}" for a in ACTIONS},
        "conf_carry": "confusion logit carried over when already confused",
        "conf_clarify": "drop of the confusion logit when repeating/explaining to a confused PwD",
        "rel_explain_nr": "gain of the relevance drive when explaining to a confused PwD who "
                          "gave no response",
        **{f"stay_{a}": f"probability that the state persists under an {a} prompt"
           if a == "easy" else f"probability that the state persists under a {a} prompt"
           for a in PROMPTS},
    }
    DEFAULTS = {"rel_explain_nr": 0.0, **{f"stay_{a}": 0.0 for a in PROMPTS}}

    @classmethod
    def tables(cls, knobs: Mapping[str, float], space: Space,
               actions: tuple[str, ...]) -> np.ndarray:
        """``P[a, s, s']`` in the given state and action order. Raises ``ValueError`` for
        knobs outside the family (unordered cuts)."""
        k = knobs
        for low, high in (("rel_cut_ir", "rel_cut_rr"), ("emo_cut_neu", "emo_cut_pos")):
            if not k[low] < k[high]:
                raise ValueError(f"{low} ({k[low]}) must be below {high} ({k[high]})")
        f = paper_factors(space)
        rel, emo, conf = (x.astype(float) for x in f[:3])
        bad = f.bad.astype(float)
        comfort = np.array([a == "comfort" for a in actions], dtype=float)[:, None]
        clarify = np.array([a in ("repeat", "explain") for a in actions], dtype=float)[:, None]
        explain = np.array([a == "explain" for a in actions], dtype=float)[:, None]
        stay = np.array([k.get(f"stay_{a}", 0.0) for a in actions])[:, None, None]

        def drive(prefix: str) -> np.ndarray:
            return np.array([k[f"{prefix}_{a}"] for a in actions])[:, None]

        z_rel = (drive("rel") + k["rel_carry"] * (rel - 1) - k["rel_negative"] * (emo == -1)
                 - k["rel_confused"] * conf + k["rel_comfort_bad"] * comfort * bad
                 + k["rel_clarify"] * clarify * conf
                 + k["rel_explain_nr"] * explain * conf * (rel == 0))
        z_emo = (drive("emo") + k["emo_carry"] * emo - k["emo_confused"] * conf
                 + k["emo_comfort_bad"] * comfort * bad + k["emo_clarify"] * clarify * conf)
        z_conf = drive("conf") + k["conf_carry"] * conf - k["conf_clarify"] * clarify * conf

        p_rel = _ordered(z_rel, k["rel_cut_ir"], k["rel_cut_rr"])      # (A, S, 3)
        p_emo = _ordered(z_emo, k["emo_cut_neu"], k["emo_cut_pos"])    # (A, S, 3)
        yes = _sigmoid(z_conf)
        p_conf = np.stack([1.0 - yes, yes], axis=-1)                    # (A, S, 2)

        drawn = p_rel[:, :, f.rel] * p_emo[:, :, f.emo + 1] * p_conf[:, :, f.conf]
        return (1.0 - stay) * drawn + stay * np.eye(space.n_states)[None]


def _ordered(z: np.ndarray, cut_low: float, cut_high: float) -> np.ndarray:
    """Ordered logit over three levels: P(level >= 1) = sigmoid(z - cut_low), P(level = 2) =
    sigmoid(z - cut_high)."""
    at_least_mid = _sigmoid(z - cut_low)
    top = _sigmoid(z - cut_high)
    return np.stack([1.0 - at_least_mid, at_least_mid - top, top], axis=-1)


FAMILIES = {"yuan2021": Yuan2021}


def knobs_of(model: PwdModel) -> dict[str, tuple[str, int | None, str, float]]:
    """Every knob of the model by the name a study and the sensitivity report give it
    (``rel_easy``; ``<kind>.rel_easy`` per trigger kind of a model with kinds): its family,
    kind (None without kinds), knob and value."""
    if model.kinds is None:
        return {} if model.family is None else \
            {k: (model.family, None, k, v) for k, v in model.knobs.items()}
    return {f"{kind}.{k}": (family, j, k, v)
            for j, (kind, (family, knobs)) in enumerate(zip(model.kinds.names,
                                                             model.kinds.families, strict=True))
            if family is not None for k, v in knobs}


def with_knobs(model: PwdModel, knobs: Mapping[str, float]) -> PwdModel:
    """``model`` (of a parametric family) with some knobs changed and its tables recomputed by
    the family (per trigger kind, knobs named ``<kind>.<knob>``). Raises ``ValueError`` where
    the knobs leave the family (unordered cuts)."""
    if model.kinds is not None:
        return _kind_knobs(model, knobs)
    if model.family is None:
        raise ValueError(f"model {model.name!r} has no parametric family")
    merged = {**model.knobs, **knobs}
    tables = FAMILIES[model.family].tables(merged, model.space, model.actions)
    tables.setflags(write=False)
    return dataclasses.replace(model, transitions=tables, knobs=MappingProxyType(merged))


def _kind_knobs(model: PwdModel, knobs: Mapping[str, float]) -> PwdModel:
    kinds = model.kinds
    assert kinds is not None
    known = knobs_of(model)
    unknown = [k for k in knobs if k not in known]
    if unknown:
        raise ValueError(f"model {model.name!r} has no knob {unknown[0]!r}")
    S = kinds.base.n_states
    tables = np.array(model.transitions)
    families = list(kinds.families)
    for j, (family, own) in enumerate(kinds.families):
        given = {known[k][2]: v for k, v in knobs.items() if known[k][1] == j}
        if not given:
            continue
        merged = {**dict(own), **given}
        assert family is not None
        block = slice(j * S, (j + 1) * S)
        tables[:, block, block] = FAMILIES[family].tables(merged, kinds.base, model.actions)
        families[j] = (family, tuple(merged.items()))
    tables.setflags(write=False)
    return dataclasses.replace(model, transitions=tables,
                               kinds=dataclasses.replace(kinds, families=tuple(families)))
