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

Where the first trigger's kind is drawn or chosen by the robot (``[kinds] first``), a session
starts in one more state, the *opening* (:class:`Opening`), whose rows are those of the initial
state under each kind: chosen with the kind, or, drawn, mixed over the kinds (a row per plan
of one action per kind, since the robot knows the kind before it prompts). Its round is the
session's first, so no round or discount passes before it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..machine import available_memory
from ..mdp import MDP
from ..mdp.core import concatenated_ranges
from ..mdp.errors import ModelError, OptionError
from ..mdp.graph import closure, layers_from_edges
from ..mdp.horizon import FiniteHorizon
from ..model import ChoiceOutcome, PwdModel

if TYPE_CHECKING:      # loaded where a session is drawn: a check or a solve does not need it
    from ..mdp.sampling import Sampler, StandIns

ABSORB = -1  # row_action of the self-loop of an absorbing state


@dataclass(frozen=True, eq=False)
class Opening:
    """The state a session opens in where the first trigger's kind is drawn or chosen (see the
    module docstring). Row i of the opening takes, under kind j with probability
    ``weights[i, j]``, the learnable action ``actions[i, j]`` in the start state
    ``starts[j]``: its entries are those rows' entries, weighted. Exact methods read its rows
    as any others; a sampler resolves a row to one start state and that state's row first
    (:meth:`start_rows`), so a session's first round is logged in the state it was in.

    Attributes
    ----------
    state : int
        The opening's augmented state.
    starts : ndarray of int, shape (J,)
        Each kind's start state (the initial PwD state of that kind, k = 0, trigger 1).
    actions : ndarray of int, shape (O, J)
        Per row, the action under each kind; -1 where a row does not take the kind.
    weights : ndarray, shape (O, J)
        Per row, each kind's probability: 1 for the kind chosen, or the first probabilities.
    drawn : bool
        Whether the kind is drawn (else the robot chooses it).
    first_action : int
        The action id (choice label) of its first row; row i's is ``first_action + i``.
    """

    state: int
    starts: np.ndarray
    actions: np.ndarray
    weights: np.ndarray
    drawn: bool
    first_action: int

    @property
    def n_rows(self) -> int:
        return self.actions.shape[0]

    def start_rows(self, action_rows: np.ndarray) -> np.ndarray:
        """Per opening row and kind, the row of the start state it takes (shape (O, J), -1
        where the row does not take the kind); ``action_rows`` as
        :attr:`CompiledModel.action_rows`."""
        picked = action_rows[self.starts[None, :], np.maximum(self.actions, 0)]
        return np.where(self.actions >= 0, picked, -1)

    def kind_chosen(self) -> np.ndarray:
        """Per opening row, the kind it chooses (-1 where the kind is drawn)."""
        return np.full(self.n_rows, -1) if self.drawn else (self.actions >= 0).argmax(axis=1)

    def rows_for(self, at_start: np.ndarray, first=None) -> np.ndarray:
        """The opening rows (0-based among its rows) of strategies that take ``at_start[b,
        j]`` in the start state of kind j (shape (B, J)) and, where the robot chooses, open
        with the kind ``first[b]`` (shape (B,))."""
        want = np.array(at_start, dtype=np.int64, ndmin=2)
        if not self.drawn:
            if first is None:
                raise ValueError("the robot chooses the first kind: say which")
            keep = np.arange(self.starts.size)[None, :] == np.asarray(first)[:, None]
            want = np.where(keep, want, -1)
        # each row's actions as one number (-1 shifted to 0), looked up in the table's
        key = self._key(self.actions)
        order = np.argsort(key)
        found = np.searchsorted(key[order], self._key(want))
        return order[np.minimum(found, order.size - 1)]

    def _key(self, actions: np.ndarray) -> np.ndarray:
        base = int(self.actions.max()) + 2
        return ((actions + 1) * base ** np.arange(actions.shape[1])[::-1]).sum(axis=1)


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
    opening : Opening or None
        Where the first trigger's kind is drawn or chosen: the state a session opens in (the
        MDP's initial state); its PwD state is the first kind's start, k = choice_after + 1
        (neither deciding nor forced).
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
    opening: Opening | None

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
        good = mdp.expect(mdp.labels[self.model.good_rule].astype(float)) * self.prompts
        bad = mdp.expect(mdp.labels["bad"].astype(float)) * (mdp.row_action != ABSORB)
        return {"reward": mdp.reward, "good": good, "bad": bad}

    @cached_property
    def prompts(self) -> np.ndarray:
        """Per row, whether it is a learnable action (a prompt): the decision rows and the
        opening's (each a prompt in a start state), not the forced choice or a self-loop."""
        mdp = self.mdp
        opening = -1 if self.opening is None else self.opening.state
        return ((mdp.row_action >= 0) & (mdp.row_action < self.model.n_actions)) \
            | (mdp.row_state == opening)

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
        # the first row of each (state, column): the first offer where there are several
        cell, first = np.unique(mdp.row_state * (A + 1) + column, return_index=True)
        rows.flat[cell] = first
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
        from ..mdp.sampling import Sampler
        return Sampler.of(self.mdp)

    @cached_property
    def stand_ins(self) -> StandIns:
        """The opening's rows as the sampler resolves them, each to the row of the start
        state of its kind (chosen, or drawn from the session's stream); none where the first
        kind is given."""
        from ..mdp.sampling import StandIns
        op = self.opening
        if op is None:
            return StandIns.none()
        return StandIns.of(int(self.mdp.row_start[op.state]), op.start_rows(self.action_rows),
                           op.kind_chosen(), op.weights[0])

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
        """The episodic form as one explicit MDP.

        Returns
        -------
        MDP
            Its states are the reachable (t, s, k, m), t < horizon, listed round by round (the
            order of ``np.nonzero(live)``), then the absorbing ``stopped`` and ``ended``
            (entered on truncation too). Its discounted values equal backward induction's.
        """
        return self.unroll_with_rows()[0]

    def unroll_with_rows(self) -> tuple[MDP, np.ndarray]:
        """:meth:`unroll`, and where each of its rows comes from.

        Returns
        -------
        unrolled : MDP
            As :meth:`unroll`.
        kernel_row : ndarray of int, shape (unrolled.n_rows,)
            The kernel row each unrolled row copies, so that any per-row measure of the kernel
            carries over.
        """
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
        row_src = np.repeat(kernel.row_start[x_of], rows_per) + concatenated_ranges(rows_per)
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
    kinds = model.kinds
    if kinds is not None and kinds.opening is not None:      # A**J rows where drawn
        width = kinds.base.n_states * (kinds.n_kinds if kinds.opening == "drawn" else 1)
        opening = kinds.opening_rows(A) * width * BYTES_PER_ENTRY
        if opening > max(per_entry, per_round):
            entry = "kinds.first"
        per_entry += opening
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
    """The episodic form of a model: the per-round kernel over every (s, k, m), applied for
    ``max_rounds`` rounds.

    Parameters
    ----------
    model : PwdModel
        The model.
    reward_set : str or None
        The reward set the kernel's rewards come from (default: the model's).

    Returns
    -------
    EpisodicModel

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
    """The stationary form of a model: states (s, k) and ``stopped``, no round or trigger limit.

    Parameters
    ----------
    model : PwdModel
        The model.
    reward_set : str or None
        The reward set (default: the model's).

    Returns
    -------
    StationaryModel

    Raises
    ------
    ModelError
        For an unknown reward set, or sizes that would not fit in memory.
    """
    check_memory(model, episodic=False)
    parts = _compile(model, model.reward_set(reward_set), 1, False)
    del parts["layers"], parts["ended"]
    return StationaryModel(**parts)


FORMS: dict[str, Callable[..., CompiledModel]] = {
    "episodic": compile_episodic, "stationary": compile_stationary}


def compile_model(model: PwdModel, reward_set: str | None = None,
                  form: str = "episodic") -> CompiledModel:
    """Compile a model into the named form.

    Parameters
    ----------
    model : PwdModel
        The model.
    reward_set : str or None
        The reward set (default: the model's).
    form : {"episodic", "stationary"}
        A key of :data:`FORMS`.

    Returns
    -------
    CompiledModel
        :func:`compile_episodic`'s or :func:`compile_stationary`'s answer.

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
    opening: int
    initial: int
    starts: np.ndarray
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
    pwd, k, m = (np.concatenate([a, np.full(pad, fill)])
                 for a, fill in ((s_of, -1), (k_of, 0), (m_of, 0)))
    initial = int(augmented_index(model.initial, 0, 1, S, K))
    starts = np.array([initial])
    opening = -1
    kinds = model.kinds
    if kinds is not None and kinds.opening is not None:
        starts = augmented_index(kinds.starts(model.initial), 0, 1, S, K)
        opening, n = n, n + 1
        pwd, k, m = (np.append(a, v) for a, v in ((pwd, model.initial), (k, K + 1), (m, 1)))
    return Layout(n=n, n_aug=n_aug, triggers=M, episodic=episodic, stopped=n_aug,
                  ended=n_aug + 1, opening=opening,
                  initial=opening if opening >= 0 else initial, starts=starts,
                  pwd=pwd, k=k, m=m, decision_states=dec, successor=successor)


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
    # each row's entries in target order (what model checkers expect): a decision state's
    # rows share their targets, so the order is found once per state, not once per row
    after = np.broadcast_to(np.arange(successor.shape[1]), successor.shape)
    if model.kinds is not None:     # a trigger kind's rows stay in its block: only its s'
        n_base = model.kinds.base.n_states
        after = (s_of[dec] // n_base * n_base)[:, None] + np.arange(n_base)
    targets = np.take_along_axis(successor, after, axis=1)
    by_target = np.argsort(targets, axis=1)
    d_state = np.repeat(dec, A)
    d_action = np.tile(np.arange(A), dec.size)
    d_after = np.repeat(np.take_along_axis(after, by_target, axis=1), A, axis=0)  # s' per entry
    d_target = np.repeat(np.take_along_axis(targets, by_target, axis=1), A, axis=0)
    d_prob = model.transitions[d_action[:, None], s_of[d_state][:, None], d_after]
    d_reward = R[d_action[:, None], d_after]                                 # R(a, s')

    frc, f_target, f_prob, f_reward, f_offer = forced_rows(model, R, lay)
    f_action = A + f_offer
    groups = [(d_state, d_action, d_target, d_prob, d_reward),
              (frc, f_action, f_target, f_prob, f_reward)]
    opening = opening_of(model, lay)
    action_names = (*model.actions, *model.offers)
    if opening is not None:
        assert model.kinds is not None
        entries = opening_entries(model, lay)
        n_open = opening.n_rows
        groups.append((np.full(n_open, opening.state), opening.first_action + np.arange(n_open),
                       entries.targets.copy(), entries.probs(model.transitions),
                       entries.rewards(R)))
        action_names += model.kinds.opening_names(model.actions)

    for _, _, *arrays in groups[1:]:
        by_target = np.argsort(arrays[0], axis=1)
        for a in arrays:
            a[...] = np.take_along_axis(a, by_target, axis=1)

    terminals = np.array([stopped, ended] if episodic else [stopped])
    groups.append((terminals, np.full(terminals.size, ABSORB), terminals[:, None],
                   np.ones((terminals.size, 1)), np.zeros((terminals.size, 1))))
    row_state, row_action = (np.concatenate([g[i] for g in groups]) for i in (0, 1))
    widths = np.concatenate([np.full(g[0].size, g[2].shape[1]) for g in groups])
    entry_target, entry_prob, entry_reward = (np.concatenate([g[i].ravel() for g in groups])
                                              for i in (2, 3, 4))

    order = np.argsort(row_state, kind="stable")              # rows grouped by state
    # each row's entries are together: they move with it, in their order
    start = np.concatenate([[0], np.cumsum(widths)[:-1]])
    widths = widths[order]
    moved_start = np.concatenate([[0], np.cumsum(widths)[:-1]])
    entry_order = np.arange(widths.sum()) + np.repeat(start[order] - moved_start, widths)
    entry_row = np.repeat(np.arange(order.size), widths)
    row_state, row_action = row_state[order], row_action[order]
    entry_target = entry_target[entry_order]
    entry_prob, entry_reward = entry_prob[entry_order], entry_reward[entry_order]

    pwd, k, m, initial = lay.pwd, lay.k, lay.m, lay.initial
    # what a session can reach, from the positive entries, before the MDP is built: its
    # labels are complete when it is frozen
    positive = entry_prob > 0
    src, dst = row_state[entry_row[positive]], entry_target[positive]
    start = np.arange(n) == initial
    layers = layers_from_edges(n, src, dst, start, ep.max_rounds) if episodic else None
    labels = _labels(model, pwd, k, stopped, ended if episodic else -1, n, lay)
    labels["reachable"] = np.asarray(layers.any(axis=0) if layers is not None
                                     else closure(n, src, dst, start))
    if opening is not None:     # a session prompts in the starts it opens in (in the opening)
        labels["reachable"][opening.starts[(opening.weights > 0).any(axis=0)]] = True
    names = _StateNames(model, s_of, k_of, m_of if episodic else None,
                        ("stopped", "ended") if episodic else ("stopped",)
                        + (("opening",) if opening is not None else ()))
    mdp = MDP.from_rows(row_state, row_action, entry_row, entry_target, entry_prob, entry_reward,
                        n, gamma=ep.gamma, initial=initial, labels=labels, state_names=names,
                        action_names=action_names)
    return {"model": model, "reward_set": reward_set, "mdp": mdp, "pwd": pwd, "k": k, "m": m,
            "stopped": stopped, "ended": ended, "layers": layers, "decision_states": dec,
            "successor": successor, "opening": opening}


def opening_of(model: PwdModel, lay: Layout) -> Opening | None:
    """The :class:`Opening` of the layout ``lay`` (None where the first kind is given)."""
    kinds = model.kinds
    if lay.opening < 0 or kinds is None:
        return None
    actions, weights = kinds.opening_choices(model.n_actions)
    for a in (actions, weights):
        a.setflags(write=False)
    return Opening(state=lay.opening, starts=lay.starts, actions=actions, weights=weights,
                   drawn=kinds.opening == "drawn",
                   first_action=model.n_actions + len(model.offers))


@dataclass(frozen=True, eq=False)
class OpeningEntries:
    """Where the opening's rows' entries come from (:func:`opening_entries`): entry block c of
    row i is the row of learnable action ``action[i, c]`` in PwD state ``start[i, c]`` over
    the states ``block[i, c]`` (that start's kind), weighted ``weight[i, c]``; one block per
    row where the robot chooses the kind, one per kind where it is drawn.

    Attributes
    ----------
    targets : ndarray of int, shape (O, W)
        The rows' targets (W = blocks x states of a kind).
    action, start : ndarray of int, shape (O, C)
    weight : ndarray, shape (O, C)
    block : ndarray of int, shape (O, C, n)
    """

    targets: np.ndarray
    action: np.ndarray
    start: np.ndarray
    weight: np.ndarray
    block: np.ndarray

    def probs(self, transitions: np.ndarray) -> np.ndarray:
        """The rows' probabilities (..., O, W) under the tables ``transitions[..., a, s,
        s']`` (one model's, or a batch's)."""
        got = transitions[..., self.action[..., None], self.start[..., None], self.block]
        return (self.weight[..., None] * got).reshape(*transitions.shape[:-3],
                                                      *self.targets.shape)

    def rewards(self, R: np.ndarray) -> np.ndarray:
        """The rows' rewards (O, W) under the reward table ``R[a, s']``."""
        return R[self.action[..., None], self.block].reshape(self.targets.shape)


def opening_entries(model: PwdModel, lay: Layout) -> OpeningEntries:
    """The opening's rows (:func:`opening_of`) as weighted copies of the start states' rows:
    each takes its kind's block of them (every kind's, weighted by the first probabilities,
    where the kind is drawn)."""
    opening = opening_of(model, lay)
    assert opening is not None and model.kinds is not None
    n = model.kinds.base.n_states
    pos = np.searchsorted(lay.decision_states, opening.starts)        # (J,)
    if opening.drawn:
        kinds = np.broadcast_to(np.arange(opening.starts.size), opening.actions.shape)
    else:                            # the one kind each row takes
        kinds = opening.kind_chosen()[:, None]
    block = kinds[..., None] * n + np.arange(n)                         # (O, C, n)
    targets = lay.successor[pos[kinds][..., None], block]
    return OpeningEntries(targets=targets.reshape(opening.n_rows, -1),
                          action=np.take_along_axis(opening.actions, kinds, axis=1),
                          start=lay.pwd[opening.starts][kinds],
                          weight=np.take_along_axis(opening.weights, kinds, axis=1),
                          block=block)


def fixed_rows(model: PwdModel, R: np.ndarray, lay: Layout
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rows of the states that are neither deciding nor absorbing, as the engine's
    tabular fast path reads them: the forced rows (:func:`forced_rows`), then the opening's
    (:func:`opening_entries`), padded to one width (entries of probability 0 into
    ``stopped``). Their states, targets, probabilities, rewards, and per row its action less
    ``n_actions`` (the offer, or for the opening's rows the number of offers plus the row)."""
    states, targets, probs, rewards, offer = forced_rows(model, R, lay)
    opening = opening_of(model, lay)
    if opening is None:
        return states, targets, probs, rewards, offer
    entries = opening_entries(model, lay)
    o_probs = entries.probs(model.transitions)
    width = max(targets.shape[1], o_probs.shape[1])

    def both(forced: np.ndarray, of_opening: np.ndarray, pad) -> np.ndarray:
        return np.concatenate([pad_columns(forced, width, pad), pad_columns(of_opening, width,
                                                                            pad)])

    return (np.concatenate([states, np.full(opening.n_rows, opening.state)]),
            both(targets, entries.targets, lay.stopped), both(probs, o_probs, 0.0),
            both(rewards, entries.rewards(R), 0.0),
            np.concatenate([offer, len(model.offers) + np.arange(opening.n_rows)]))


def pad_columns(a: np.ndarray, width: int, value) -> np.ndarray:
    """``a`` (..., W) with columns of ``value`` appended up to ``width``."""
    extra = width - a.shape[-1]
    return a if extra == 0 else np.concatenate(
        [a, np.full((*a.shape[:-1], extra), value, dtype=a.dtype)], axis=-1)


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


def _labels(model: PwdModel, pwd, k, stopped: int, ended: int, n: int,
            lay: Layout) -> dict[str, np.ndarray]:
    """The compiled labels; the opening has those its start states all have (a label of the
    trigger kind, not yet known there, is off)."""
    labels = {name: np.where(pwd >= 0, mask[np.maximum(pwd, 0)], False)
              for name, mask in model.masks().items()}
    if lay.opening >= 0:
        for name, mask in model.masks().items():
            labels[name][lay.opening] = bool(mask[lay.pwd[lay.starts]].all())
    labels["stopped"] = np.arange(n) == stopped
    labels["ended"] = np.arange(n) == ended
    labels["forced"] = (pwd >= 0) & (k == model.episode.choice_after)
    if lay.opening >= 0:
        labels["opening"] = np.arange(n) == lay.opening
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
