"""Compile a PwD model into its augmented MDP: the semantics of rtplan, each rule written once.

An augmented state is (s, k, m): PwD state s, the run k = 0..K of bad moments (K =
``choice_after``) and the memory trigger m = 1..M (M = ``max_triggers``), plus the absorbing
``stopped`` and ``ended``. Whether s is a bad moment is the model's rule ``bad``
(:mod:`rtplan.model.rules`). One round is one robot action:

* k < K: the robot picks a learnable action a; s' ~ P(.|s, a); k' = k+1 if bad(s') else 0;
  m' = m; reward R(a, s') (:mod:`rtplan.model.rewards`: in the paper's model emotion(s') +
  confusion(s') + relevance(a, s')).
* k = K: the choice is forced. stop -> ``stopped`` (reward ``stop_reward``); continue -> (s, 1, m)
  with reward R(choice, s); change -> (c, 0, m+1) with reward R(choice, c), c the model's
  ``change_to`` state (NR-Neu-No in the paper's), or ``ended`` (same reward) when m = M.

Forms, each its own type
------------------------
:class:`EpisodicModel`    the real objective: the per-round *kernel* above over every (s, k, m),
                          applied for ``max_rounds`` rounds, after which the session is truncated
                          (``ended``, no terminal reward). The kernel is the same at every round,
                          so backward induction runs on it layer by layer; ``layers[t]`` marks the
                          states reachable at round t, and :meth:`EpisodicModel.unroll` gives the
                          explicit time-indexed MDP of the reachable states only (what exports
                          and outside checkers read).
:class:`StationaryModel`  states (s, k) and ``stopped``: no round or trigger limit (change ->
                          (c, 0)); infinite discounted horizon.

Both hold every (s, k[, m]) so that a strategy is defined in each PwD state and k (the reports
show them all); the label ``reachable`` says which ones the start state can reach.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from ..machine import available_memory
from ..mdp import MDP
from ..mdp.errors import ModelError, OptionError
from ..mdp.graph import closure, layers_from_edges
from ..mdp.horizon import FiniteHorizon
from ..mdp.sampling import Sampler
from ..model import ChoiceOutcome, PwdModel

ABSORB = -1  # row_action of the self-loop of an absorbing state


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """What both forms share: the MDP whose rows a strategy chooses among, and the meaning of
    its states.

    Attributes
    ----------
    model : PwdModel
    reward_set : str
    mdp : MDP
        The rows a strategy picks: in :class:`EpisodicModel` the per-round kernel (applied
        ``horizon`` times), in :class:`StationaryModel` the MDP itself.
    pwd, k, m : ndarray of int, shape (n_states,)
        The PwD state index, bad-moment run and trigger of each augmented state (-1 and 0 for
        the absorbing states; m is 1 throughout in the stationary form).
    stopped : int
        The absorbing state the PwD's stop leads to.
    decision_states : ndarray of int
        The states with k < choice_after, where the robot picks a learnable action.
    successor : ndarray of int, shape (n_decision, n_pwd)
        ``successor[i, s']``: the augmented state after a learnable action in
        ``decision_states[i]`` when the PwD moves to s' (the rows of ``mdp`` are built from it;
        it is defined for every s', also where P(s'|s,a) = 0).
    """

    form: ClassVar[str]

    model: PwdModel
    reward_set: str
    mdp: MDP
    pwd: np.ndarray
    k: np.ndarray
    m: np.ndarray
    stopped: int
    decision_states: np.ndarray
    successor: np.ndarray

    @property
    def n_states(self) -> int:
        """Number of augmented states."""
        return self.mdp.n_states

    @property
    def choice_after(self) -> int:
        """K: the bad moments in a row after which the choice is forced."""
        return self.model.episode.choice_after

    @cached_property
    def terminal(self) -> np.ndarray:
        """The absorbing states (bool, shape (n_states,)): a session there is over."""
        return self.pwd < 0

    @cached_property
    def row_measures(self) -> dict[str, np.ndarray]:
        """Per row, what an exact evaluation sums: the expected reward ("reward"), P(the next
        moment is good, the model's ``good_rule``) after a learnable action ("good"), and
        P(the next moment is bad) ("bad"). Made once per model: curves evaluate thousands of
        strategies."""
        mdp = self.mdp
        learnable = (mdp.row_action >= 0) & (mdp.row_action < self.model.n_actions)
        good = mdp.expect(mdp.labels[self.model.good_rule].astype(float)) * learnable
        bad = mdp.expect(mdp.labels["bad"].astype(float)) * (mdp.row_action != ABSORB)
        return {"reward": mdp.reward, "good": good, "bad": bad}

    @cached_property
    def stop_step(self) -> np.ndarray:
        """Per row, the probability that this round enters ``stopped`` (0 in it): summed over
        rounds without discount, the probability of stopping."""
        stopped = self.mdp.labels["stopped"]
        return self.mdp.expect(stopped.astype(float)) * ~stopped[self.mdp.row_state]

    @cached_property
    def action_rows(self) -> np.ndarray:
        """``rows[x, a]``: the row of learnable action a in state x (shape (n_states,
        n_actions + 1)); column ``n_actions`` is the row of a state whose move is not the
        robot's (the forced choice, an absorbing self-loop; where the robot chooses the kind it
        offers, the first offer's), and -1 marks what a state lacks."""
        mdp, A = self.mdp, self.model.n_actions
        rows = np.full((mdp.n_states, A + 1), -1, dtype=np.int64)
        column = np.where((mdp.row_action >= 0) & (mdp.row_action < A), mdp.row_action, A)
        # written last to first: where the robot offers one of several kinds, the first offer
        rows[mdp.row_state[::-1], column[::-1]] = np.arange(mdp.n_rows)[::-1]
        return rows

    @cached_property
    def decision_k(self) -> np.ndarray:
        """Per PwD state (shape (S,)), the first k < K with which a session can decide there
        (0 where none does): the k whose action stands for the state in a table."""
        return first_decision_k(self.pwd, self.k, self.mdp.labels["reachable"],
                                self.model.n_states, self.choice_after)

    def state(self, pwd: int, k: int, m: int = 1) -> int:
        """Index of the augmented state (PwD state index, k, m)."""
        return augmented_index(pwd, k, m, self.model.n_states, self.choice_after)


@dataclass(frozen=True, eq=False)
class EpisodicModel(CompiledModel):
    """The episodic form: the per-round kernel ``mdp`` over every (s, k, m), ``stopped`` and
    ``ended``, applied for ``horizon`` rounds.

    Attributes
    ----------
    horizon : int
        Rounds in a session (``max_rounds``).
    ended : int
        The absorbing state of a session that ran out of triggers.
    layers : ndarray of bool, shape (horizon + 1, n_states)
        ``layers[t]``: reachable from the start in exactly t rounds.
    """

    form: ClassVar[str] = "episodic"

    horizon: int
    ended: int
    layers: np.ndarray

    @property
    def kernel(self) -> MDP:
        """The per-round kernel (``mdp``)."""
        return self.mdp

    @cached_property
    def sampler(self) -> Sampler:
        """The kernel's rows as the one sampler draws them (simulated sessions, the
        Gymnasium environment, the learners)."""
        return Sampler.of(self.mdp)

    @cached_property
    def finite(self) -> FiniteHorizon:
        """The episodic form as the engine's finite-horizon problem: the kernel applied for
        ``horizon`` rounds, a session still going at the end truncated into ``ended``."""
        return FiniteHorizon(self.mdp, self.horizon, end=self.ended, final=self.terminal)

    @cached_property
    def live(self) -> np.ndarray:
        """``live[t, x]``: x is reachable in exactly t rounds and not absorbing, t < horizon:
        the states of the unrolled MDP, round by round (bool, shape (horizon, n_states))."""
        return self.layers[:self.horizon] & ~self.terminal

    def unroll(self) -> MDP:
        """The episodic form as one explicit MDP over the reachable (t, s, k, m), t < horizon,
        plus absorbing ``stopped`` and ``ended`` (entered on truncation too). Its discounted
        values equal backward induction's; its states are listed round by round (the order of
        ``np.nonzero(live)``), then ``stopped``, ``ended``."""
        return self.unroll_with_rows()[0]

    def unroll_with_rows(self) -> tuple[MDP, np.ndarray]:
        """:meth:`unroll`, and the kernel row each of its rows copies (so that any per-row
        measure of the kernel carries over)."""
        kernel, T = self.mdp, self.horizon
        live = self.live
        counts = live.sum(axis=1)
        offset = np.concatenate([[0], np.cumsum(counts)])
        n_live = int(offset[-1])
        stopped_id, ended_id = n_live, n_live + 1
        # id_at[t, x]: the unrolled index of kernel state x at round t (terminals shared)
        id_at = np.full((T + 1, kernel.n_states), -1)
        for t in range(T):
            id_at[t, live[t]] = offset[t] + np.arange(counts[t])
        id_at[T, :] = ended_id                                   # truncation
        id_at[:, self.stopped] = stopped_id
        id_at[:, self.ended] = ended_id

        t_of, x_of = np.nonzero(live)                            # round-major, as the ids
        rows_per = np.diff(kernel.row_start)[x_of]
        row_src = np.repeat(kernel.row_start[x_of], rows_per) + _ranges(rows_per)
        row_t = np.repeat(t_of, rows_per)
        sub = kernel.select_rows(row_src)
        entry_t = np.repeat(row_t, np.diff(sub.indptr))
        targets = id_at[entry_t + 1, sub.indices]

        row_state = np.concatenate([np.repeat(np.arange(n_live), rows_per),
                                    [stopped_id, ended_id]])
        row_action = np.concatenate([kernel.row_action[row_src], [ABSORB, ABSORB]])
        n_rows = row_src.size
        entry_row = np.concatenate([np.repeat(np.arange(n_rows), np.diff(sub.indptr)),
                                    [n_rows, n_rows + 1]])
        labels = {name: np.concatenate([mask[x_of], [mask[self.stopped], mask[self.ended]]])
                  for name, mask in kernel.labels.items() if name != "reachable"}
        names = _RoundNames(kernel.state_names, t_of, x_of, ("stopped", "ended"))
        labels["init"] = np.zeros(n_live + 2, dtype=bool)
        labels["init"][id_at[0, kernel.initial]] = True
        unrolled = MDP.from_rows(
            row_state, row_action, entry_row, np.concatenate([targets, [stopped_id, ended_id]]),
            np.concatenate([sub.data, [1.0, 1.0]]), np.concatenate([sub.entry_reward, [0.0, 0.0]]),
            n_live + 2, gamma=kernel.gamma, initial=int(id_at[0, kernel.initial]),
            labels=labels, state_names=names, action_names=kernel.action_names)
        # rows keep their order (grouped by state already); the terminals' self-loops last
        kernel_row = np.concatenate([row_src, kernel.row_start[[self.stopped, self.ended]]])
        return unrolled, kernel_row


@dataclass(frozen=True, eq=False)
class StationaryModel(CompiledModel):
    """The stationary form: states (s, k) and ``stopped``, no round or trigger limit; the
    infinite discounted horizon."""

    form: ClassVar[str] = "stationary"


def first_decision_k(pwd: np.ndarray, k: np.ndarray, seen: np.ndarray, n_pwd: int,
                     choice_after: int) -> np.ndarray:
    """Per PwD state (shape (n_pwd,)), the first k < ``choice_after`` of a ``seen``
    augmented state (pwd, k, m), 0 where there is none."""
    hit = np.zeros((n_pwd, choice_after), dtype=bool)
    on = seen & (pwd >= 0) & (k < choice_after)
    hit[pwd[on], k[on]] = True
    return np.where(hit.any(axis=1), hit.argmax(axis=1), 0)


def augmented_index(pwd, k, m, n_pwd: int, choice_after: int):
    """Index of the augmented state (PwD state index, k, m) (scalars or arrays): the one
    layout rule, trigger-major, then k, then the PwD state."""
    return ((m - 1) * (choice_after + 1) + k) * n_pwd + pwd


# bytes a compile and an exact solve hold per kernel entry (the CSR arrays, their padded copy
# and the build's temporaries) and per (round, state) of the episodic form (layers, values and
# policies of the optimum and of the two P(stop) bounds, the state distributions)
BYTES_PER_ENTRY = 120
BYTES_PER_ROUND_STATE = 60


def memory_needed(model: PwdModel, episodic: bool = True) -> tuple[int, str]:
    """Bytes that compiling and solving the form will hold (an estimate from the sizes), and
    the model entry that drives it."""
    ep = model.episode
    S, A, K = model.n_states, model.n_actions, ep.choice_after
    M = ep.max_triggers if episodic else 1
    entries = S * M * (K * A * S + 3)
    per_entry = entries * BYTES_PER_ENTRY
    per_round = (ep.max_rounds + 1) * (S * (K + 1) * M + 2) * BYTES_PER_ROUND_STATE \
        if episodic else 0
    entry = "episode.max_rounds" if per_round > per_entry else "episode.max_triggers"
    return per_entry + per_round, entry


def check_memory(model: PwdModel, episodic: bool = True) -> None:
    """Refuse, before any work, a model whose compile and solve would not fit in memory."""
    need, entry = memory_needed(model, episodic)
    have = available_memory()
    if need > have:
        raise ModelError(model.source, entry, f"the {'episodic' if episodic else 'stationary'} "
                         f"form needs about {need / 2**30:.1f} GiB of memory to compile and "
                         f"solve; this machine has {have / 2**30:.1f} GiB available")


def compile_episodic(model: PwdModel, reward_set: str | None = None) -> EpisodicModel:
    """The episodic form of ``model`` under a reward set (default: the model's).

    Raises
    ------
    ModelError
        For an unknown reward set, or sizes that would not fit in memory.
    """
    check_memory(model, episodic=True)
    parts = _compile(model, model.reward_set(reward_set), model.episode.max_triggers, True)
    layers = parts.pop("layers")
    return EpisodicModel(**parts, horizon=model.episode.max_rounds, layers=layers)


def compile_stationary(model: PwdModel, reward_set: str | None = None) -> StationaryModel:
    """The stationary form of ``model`` under a reward set (default: the model's)."""
    check_memory(model, episodic=False)
    parts = _compile(model, model.reward_set(reward_set), 1, False)
    del parts["layers"], parts["ended"]
    return StationaryModel(**parts)


FORMS: dict[str, Callable[..., CompiledModel]] = {
    "episodic": compile_episodic, "stationary": compile_stationary}


def compile_model(model: PwdModel, reward_set: str | None = None,
                  form: str = "episodic") -> CompiledModel:
    """Compile ``model`` into the named form (a key of :data:`FORMS`).

    Raises
    ------
    ModelError
        For an unknown form or reward set.
    """
    if form not in FORMS:
        raise OptionError("form", form, f"is not a form (use {' or '.join(FORMS)})")
    return FORMS[form](model, reward_set)


@dataclass(frozen=True, eq=False)
class Layout:
    """Where a session can be, before any row is built: the augmented states of triggers
    1..M, their factors and the successor table (:class:`CompiledModel`'s fields of the same
    names). ``n_aug`` states (s, k, m), then ``stopped`` and (episodic form) ``ended``."""

    n: int
    n_aug: int
    triggers: int
    episodic: bool
    stopped: int
    ended: int
    initial: int
    pwd: np.ndarray
    k: np.ndarray
    m: np.ndarray
    decision_states: np.ndarray
    successor: np.ndarray


def layout(model: PwdModel, M: int, episodic: bool) -> Layout:
    """The :class:`Layout` of ``model`` with triggers 1..M."""
    S, K = model.n_states, model.episode.choice_after
    bad = model.masks()["bad"]
    n_aug = S * (K + 1) * M
    n = n_aug + (2 if episodic else 1)
    state_id = np.arange(n_aug)
    s_of, k_of, m_of = state_id % S, (state_id // S) % (K + 1), state_id // (S * (K + 1)) + 1
    # decision states: every (s, k < K, m); successor[i, s'] is where the session goes when
    # the next PwD state is s' (defined even where P(s'|s,a) = 0: sensitivities need it)
    dec = state_id[k_of < K]
    # augmented_index(s', k' = k + 1 if bad(s') else 0, m), built in two passes over (dec, S)
    reset = augmented_index(0, 0, m_of[dec], S, K)
    successor = np.where(bad[None, :], (reset + (k_of[dec] + 1) * S)[:, None],
                         reset[:, None]) + np.arange(S)[None, :]
    pad = n - n_aug
    return Layout(n=n, n_aug=n_aug, triggers=M, episodic=episodic, stopped=n_aug,
                  ended=n_aug + 1,
                  initial=int(augmented_index(model.initial, 0, 1, S, K)),
                  pwd=np.concatenate([s_of, np.full(pad, -1)]),
                  k=np.concatenate([k_of, np.zeros(pad, int)]),
                  m=np.concatenate([m_of, np.zeros(pad, int)]),
                  decision_states=dec, successor=successor)


def _compile(model: PwdModel, reward_set: str, M: int, episodic: bool) -> dict:
    """The rows of the rules above for triggers 1..M, and the fields both forms share."""
    R = model.reward_table(reward_set)                          # (A+1, S), forced last
    ep = model.episode
    A = model.n_actions
    lay = layout(model, M, episodic)
    n, n_aug, stopped, ended = lay.n, lay.n_aug, lay.stopped, lay.ended
    s_of, k_of, m_of = lay.pwd[:n_aug], lay.k[:n_aug], lay.m[:n_aug]
    dec, successor = lay.decision_states, lay.successor
    # decision rows: each decision state and learnable action a; entries over s'
    d_state = np.repeat(dec, A)
    d_action = np.tile(np.arange(A), dec.size)
    d_target = np.repeat(successor, A, axis=0)
    d_prob = model.transitions[d_action, s_of[d_state]]                     # (rows, S)
    d_reward = R[d_action]                                                   # R(a, s')
    if model.kinds is not None:     # a trigger kind's rows stay in its block: only its s'
        n_base = model.kinds.base.n_states
        block = (s_of[d_state] // n_base * n_base)[:, None] + np.arange(n_base)
        d_target, d_prob, d_reward = (np.take_along_axis(x, block, axis=1)
                                      for x in (d_target, d_prob, d_reward))

    frc, f_target, f_prob, f_reward, f_offer = forced_rows(model, R, lay)
    f_action = A + f_offer

    # each row's entries in target order (what model checkers expect): sort within rows
    for arrays in ((d_target, d_prob, d_reward), (f_target, f_prob, f_reward)):
        by_target = np.argsort(arrays[0], axis=1)
        for a in arrays:
            a[...] = np.take_along_axis(a, by_target, axis=1)

    terminals = np.array([stopped, ended] if episodic else [stopped])
    row_state = np.concatenate([d_state, frc, terminals])
    row_action = np.concatenate([d_action, f_action, np.full(terminals.size, ABSORB)])
    widths = [d_target.shape[1]] * d_state.size + [f_target.shape[1]] * frc.size \
        + [1] * terminals.size
    entry_target = np.concatenate([d_target.ravel(), f_target.ravel(), terminals])
    entry_prob = np.concatenate([d_prob.ravel(), f_prob.ravel(), np.ones(terminals.size)])
    entry_reward = np.concatenate([d_reward.ravel(), f_reward.ravel(), np.zeros(terminals.size)])
    entry_row = np.repeat(np.arange(row_state.size), widths)

    order = np.argsort(row_state, kind="stable")              # rows grouped by state
    new_row = np.empty_like(order)
    new_row[order] = np.arange(order.size)
    entry_row = new_row[entry_row]
    entry_order = np.argsort(entry_row, kind="stable")
    row_state, row_action = row_state[order], row_action[order]
    entry_row, entry_target = entry_row[entry_order], entry_target[entry_order]
    entry_prob, entry_reward = entry_prob[entry_order], entry_reward[entry_order]

    pwd, k, m, initial = lay.pwd, lay.k, lay.m, lay.initial
    # what a session can reach, from the positive entries, before the MDP is built: its
    # labels are complete when it is frozen
    positive = entry_prob > 0
    src, dst = row_state[entry_row[positive]], entry_target[positive]
    start = np.arange(n) == initial
    layers = layers_from_edges(n, src, dst, start, ep.max_rounds) if episodic else None
    labels = _labels(model, pwd, k, stopped, ended if episodic else -1, n)
    labels["reachable"] = np.asarray(layers.any(axis=0) if layers is not None
                                     else closure(n, src, dst, start))
    names = _StateNames(model, s_of, k_of, m_of if episodic else None,
                        ("stopped", "ended") if episodic else ("stopped",))
    mdp = MDP.from_rows(row_state, row_action, entry_row, entry_target, entry_prob, entry_reward,
                        n, gamma=ep.gamma, initial=initial, labels=labels, state_names=names,
                        action_names=(*model.actions, *model.offers))
    return {"model": model, "reward_set": reward_set, "mdp": mdp, "pwd": pwd, "k": k, "m": m,
            "stopped": stopped, "ended": ended, "layers": layers, "decision_states": dec,
            "successor": successor}


def forced_rows(model: PwdModel, R: np.ndarray, lay: Layout
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The forced rows of every offer (:func:`forced_entries`), the rows of one state together
    in offer order: their states, targets, probabilities, rewards and offers (0 where the
    robot offers no choice of kind)."""
    parts = [forced_entries(model, R, lay, o) for o in model.offered()]
    states, targets, probs, rewards = (np.concatenate(p) for p in zip(*parts, strict=True))
    offer = np.repeat(np.arange(len(parts)), parts[0][0].size)
    order = np.argsort(states, kind="stable")
    return states[order], targets[order], probs[order], rewards[order], offer[order]


def forced_entries(model: PwdModel, R: np.ndarray, lay: Layout, offered: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The forced rows of the layout ``lay``: every (s, K, m), with its entries in the order
    of :class:`~rtplan.model.ChoiceOutcome` (stop, continue, change).

    Returns
    -------
    states : ndarray of int, shape (F,)
        The forced states.
    targets, probs, rewards : ndarray, shape (F, 2 + W)
        Per outcome: the next state, its probability (``model.choice``) and its reward
        (``R``: the reward table of a reward set, shape (n_actions + 1, S)); a change has W
        entries, one per state it may lead to (:meth:`~rtplan.model.PwdModel.change_distribution`:
        one, or one per trigger kind when the next kind is drawn; where the robot chooses the
        kind, the rows of offering kind ``offered``).
    """
    S, K, M = model.n_states, model.episode.choice_after, lay.triggers
    frc = np.flatnonzero(lay.k[:lay.n_aug] == K)
    f_s, f_m = lay.pwd[frc], lay.m[frc]
    to_pwd, to_prob = (a[f_s] for a in model.change_distribution(offered))   # (F, W)
    if lay.episodic:        # a change past the last trigger ends the session
        next_m = np.minimum(f_m + 1, M)[:, None]
        change_to = np.where((f_m == M)[:, None], lay.ended,
                             augmented_index(to_pwd, 0, next_m, S, K))
    else:
        change_to = augmented_index(to_pwd, 0, 1, S, K)
    f_target = np.concatenate([np.full((frc.size, 1), lay.stopped),
                               augmented_index(f_s, 1, f_m, S, K)[:, None], change_to], axis=1)
    p = model.choice[f_s]
    f_prob = np.concatenate([p[:, [ChoiceOutcome.STOP, ChoiceOutcome.CONTINUE]],
                             p[:, [ChoiceOutcome.CHANGE]] * to_prob], axis=1)
    A = model.n_actions
    f_reward = np.concatenate([np.full((frc.size, 1), model.stop_reward), R[A, f_s][:, None],
                               R[A, to_pwd]], axis=1)
    return frc, f_target, f_prob, f_reward


def _labels(model: PwdModel, pwd, k, stopped: int, ended: int, n: int) -> dict[str, np.ndarray]:
    labels = {name: np.where(pwd >= 0, mask[np.maximum(pwd, 0)], False)
              for name, mask in model.masks().items()}
    labels["stopped"] = np.arange(n) == stopped
    labels["ended"] = np.arange(n) == ended
    labels["forced"] = (pwd >= 0) & (k == model.episode.choice_after)
    return labels


class _LazyNames(Sequence):
    """State names made when asked for: most runs never print one, and building them all is a
    measurable share of a compile. ``count`` named states, then the ``terminals``."""

    def __init__(self, count: int, terminals: tuple[str, ...]):
        self._count, self._terminals = count, terminals

    def __len__(self) -> int:
        return self._count + len(self._terminals)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = int(i)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return self._terminals[i - self._count] if i >= self._count else self._name(i)

    def _name(self, i: int) -> str:
        raise NotImplementedError


class _StateNames(_LazyNames):
    """Names of the augmented states ("NR-Neu-No k=0 m=1")."""

    def __init__(self, model, pwd, k, m, terminals):
        super().__init__(pwd.size, terminals)
        self._model, self._pwd, self._k, self._m = model, pwd, k, m

    def _name(self, i: int) -> str:
        name = f"{self._model.states[self._pwd[i]].name} k={self._k[i]}"
        return name + (f" m={self._m[i]}" if self._m is not None else "")


class _RoundNames(_LazyNames):
    """Names of the unrolled states ("t=3 NR-Neu-No k=0 m=1")."""

    def __init__(self, kernel_names, t_of, x_of, terminals):
        super().__init__(t_of.size, terminals)
        self._kernel, self._t, self._x = kernel_names, t_of, x_of

    def _name(self, i: int) -> str:
        return f"t={self._t[i]} {self._kernel[self._x[i]]}"


def _ranges(lengths: np.ndarray) -> np.ndarray:
    """``concatenate([arange(l) for l in lengths])``, vectorised."""
    ends = np.cumsum(lengths)
    return np.arange(ends[-1] if ends.size else 0) - np.repeat(ends - lengths, lengths)
