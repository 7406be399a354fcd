"""Compile a PwD model into the augmented MDP (the semantics of rtplan; docs/semantics in README).

An augmented state is (s, k, m): PwD state s, the run k = 0..K of bad moments (K =
``choice_after``) and the memory trigger m = 1..M (M = ``max_triggers``), plus the absorbing
``stopped`` and ``ended``. bad(s) <=> emotion Neg or confusion Yes. One round is one robot action:

* k < K: the robot picks a learnable action a; s' ~ P(.|s, a); k' = k+1 if bad(s') else 0; m' = m;
  reward R(a, s') = emotion(s') + confusion(s') + relevance(a, s').
* k = K: the choice is forced. stop -> ``stopped`` (reward ``stop_reward``); continue -> (s, 1, m)
  with reward R(choice, s); change -> (NR-Neu-No, 0, m+1) with reward R(choice, NR-Neu-No), or
  ``ended`` (same reward) when m = M.

Forms
-----
``episodic``   the real objective: the per-round *kernel* above over every (s, k, m), applied for
               ``max_rounds`` rounds, after which the session is truncated (``ended``, no
               terminal reward). The kernel is the same at every round, so backward induction
               runs on it layer by layer; ``layers[t]`` marks the states reachable at round t,
               and :meth:`AugmentedMDP.unroll` gives the explicit time-indexed MDP of the
               reachable states only (what exports and outside checkers read).
``stationary`` states (s, k) and ``stopped``: no round or trigger limit (change -> (NR-Neu-No,
               0)); infinite discounted horizon.

Both forms hold every (s, k[, m]) so that a strategy is defined in each PwD state and k (the
reports show them all); the label ``reachable`` says which ones the start state can reach.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .mdp import MDP
from .model import ChoiceOutcome, PwdModel

ABSORB = -1  # row_action of the self-loop of an absorbing state


@dataclass(frozen=True, eq=False)
class AugmentedMDP:
    """A compiled model: the MDP plus the meaning of its states.

    Attributes
    ----------
    mdp : MDP
        Episodic form: the per-round kernel. Stationary form: the MDP itself.
    form : {"episodic", "stationary"}
    horizon : int or None
        Rounds of the episodic form.
    pwd, k, m : ndarray of int, shape (n_states,)
        The PwD state index, bad-moment run and trigger of each augmented state (-1 and 0 for
        ``stopped``/``ended``; m is 1 throughout in the stationary form).
    layers : ndarray of bool, shape (horizon + 1, n_states), or None
        ``layers[t]``: reachable from the start in exactly t rounds (episodic form).
    decision_states, successor : ndarray
        The states with k < choice_after, and ``successor[i, s']``: the augmented state after
        a learnable action in ``decision_states[i]`` when the PwD moves to s' (the rows of
        ``mdp`` are built from it; it is defined for every s', also where P(s'|s,a) = 0).
    """

    model: PwdModel
    reward_set: str
    form: str
    mdp: MDP
    horizon: int | None
    pwd: np.ndarray
    k: np.ndarray
    m: np.ndarray
    stopped: int
    ended: int | None
    layers: np.ndarray | None
    decision_states: np.ndarray      # the states where the robot picks a learnable action
    successor: np.ndarray            # (decision state, next PwD state s') -> augmented state

    @property
    def n_states(self) -> int:
        return self.mdp.n_states

    @property
    def choice_after(self) -> int:
        return self.model.episode.choice_after

    @cached_property
    def row_measures(self) -> dict[str, np.ndarray]:
        """Per kernel row, what an exact evaluation sums: the expected reward ("reward"),
        P(the next response is RR) after a learnable action ("rr"), and P(the next moment is
        bad) ("bad"). Made once per model: curves evaluate thousands of strategies."""
        mdp = self.mdp
        learnable = (mdp.row_action >= 0) & (mdp.row_action < self.model.n_actions)
        rr = mdp.expect(mdp.labels["relevant"].astype(float)) * learnable
        bad = mdp.expect(mdp.labels["bad"].astype(float)) * (mdp.row_action != ABSORB)
        return {"reward": mdp.reward, "rr": rr, "bad": bad}

    @cached_property
    def stop_step(self) -> np.ndarray:
        """Per kernel row, the probability that this round enters ``stopped`` (0 in it):
        summed over rounds without discount, the probability of stopping."""
        stopped = self.mdp.labels["stopped"]
        return self.mdp.expect(stopped.astype(float)) * ~stopped[self.mdp.row_state]

    def state(self, pwd: int, k: int, m: int = 1) -> int:
        """Index of the augmented state (PwD state index, k, m)."""
        K, S = self.choice_after, self.model.n_states
        return ((m - 1) * (K + 1) + k) * S + pwd

    def unroll(self) -> MDP:
        """The episodic form as one explicit MDP over the reachable (t, s, k, m), t < horizon,
        plus absorbing ``stopped`` and ``ended`` (entered on truncation too). Its discounted
        values equal backward induction's; its states are listed round by round."""
        if self.form != "episodic":
            raise ValueError("only the episodic form is unrolled")
        kernel, T = self.mdp, self.horizon
        terminal = np.zeros(kernel.n_states, dtype=bool)
        terminal[[self.stopped, self.ended]] = True
        live = self.layers[:T] & ~terminal                       # (T, n)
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

        row_state = np.concatenate([np.repeat(np.arange(n_live), rows_per), [stopped_id, ended_id]])
        row_action = np.concatenate([kernel.row_action[row_src], [ABSORB, ABSORB]])
        n_rows = row_src.size
        entry_row = np.concatenate([np.repeat(np.arange(n_rows), np.diff(sub.indptr)),
                                    [n_rows, n_rows + 1]])
        labels = {name: np.concatenate([mask[x_of], [mask[self.stopped], mask[self.ended]]])
                  for name, mask in kernel.labels.items() if name != "reachable"}
        names = _RoundNames(kernel.state_names, t_of, x_of, ("stopped", "ended"))
        labels["init"] = np.zeros(n_live + 2, dtype=bool)
        labels["init"][id_at[0, kernel.initial]] = True
        return MDP.from_rows(
            row_state, row_action, entry_row, np.concatenate([targets, [stopped_id, ended_id]]),
            np.concatenate([sub.data, [1.0, 1.0]]), np.concatenate([sub.entry_reward, [0.0, 0.0]]),
            n_live + 2, gamma=kernel.gamma, initial=int(id_at[0, kernel.initial]),
            labels=labels, state_names=names, action_names=kernel.action_names)


def compile_model(model: PwdModel, reward_set: str | None = None,
                  form: str = "episodic") -> AugmentedMDP:
    """Compile ``model`` under a reward set (default: the model's) into the given form."""
    if form not in ("episodic", "stationary"):
        raise ValueError(f"form must be 'episodic' or 'stationary', not {form!r}")
    reward_set = model.default_reward if reward_set is None else reward_set
    R = model.reward_table(reward_set)                          # (A+1, S), forced last
    ep = model.episode
    S, A, K = model.n_states, model.n_actions, ep.choice_after
    M = ep.max_triggers if form == "episodic" else 1
    bad = model.masks()["bad"]

    n_aug = S * (K + 1) * M
    stopped = n_aug
    ended = n_aug + 1 if form == "episodic" else None
    n = n_aug + (2 if form == "episodic" else 1)
    state_id = np.arange(n_aug)
    s_of, k_of, m_of = state_id % S, (state_id // S) % (K + 1), state_id // (S * (K + 1)) + 1

    def aug(s, k, m):
        return ((m - 1) * (K + 1) + k) * S + s

    # decision states: every (s, k < K, m); successor[i, s'] is where the session goes when
    # the next PwD state is s' (defined even where P(s'|s,a) = 0: sensitivities need it)
    dec = state_id[k_of < K]
    k_next = np.where(bad[None, :], k_of[dec][:, None] + 1, 0)              # (dec, S)
    successor = aug(np.arange(S)[None, :], k_next, m_of[dec][:, None])
    # decision rows: each decision state and learnable action a; entries over s'
    d_state = np.repeat(dec, A)
    d_action = np.tile(np.arange(A), dec.size)
    d_target = np.repeat(successor, A, axis=0)
    d_prob = model.transitions[d_action, s_of[d_state]]                     # (rows, S)
    d_reward = R[d_action]                                                   # R(a, s')

    # forced rows: every (s, K, m); entries stop, continue, change
    frc = state_id[k_of == K]
    f_s, f_m = s_of[frc], m_of[frc]
    change_to = np.where(f_m == M, ended, aug(model.reset, 0, np.minimum(f_m + 1, M)))
    if form == "stationary":
        change_to = np.full(frc.size, aug(model.reset, 0, 1))
    f_target = np.stack([np.full(frc.size, stopped), aug(f_s, 1, f_m), change_to], axis=1)
    f_prob = model.choice[f_s][:, [ChoiceOutcome.STOP, ChoiceOutcome.CONTINUE, ChoiceOutcome.CHANGE]]
    f_reward = np.stack([np.full(frc.size, model.stop_reward), R[A, f_s],
                         np.full(frc.size, R[A, model.reset])], axis=1)

    # each row's entries in target order (what model checkers expect): sort within rows
    for arrays in ((d_target, d_prob, d_reward), (f_target, f_prob, f_reward)):
        by_target = np.argsort(arrays[0], axis=1)
        for a in arrays:
            a[...] = np.take_along_axis(a, by_target, axis=1)

    terminals = np.array([stopped] if ended is None else [stopped, ended])
    row_state = np.concatenate([d_state, frc, terminals])
    row_action = np.concatenate([d_action, np.full(frc.size, A), np.full(terminals.size, ABSORB)])
    widths = [S] * d_state.size + [3] * frc.size + [1] * terminals.size
    entry_target = np.concatenate([d_target.ravel(), f_target.ravel(), terminals])
    entry_prob = np.concatenate([d_prob.ravel(), f_prob.ravel(), np.ones(terminals.size)])
    entry_reward = np.concatenate([d_reward.ravel(), f_reward.ravel(), np.zeros(terminals.size)])
    entry_row = np.repeat(np.arange(row_state.size), widths)

    order = np.argsort(row_state, kind="stable")              # rows grouped by state
    new_row = np.empty_like(order)
    new_row[order] = np.arange(order.size)
    entry_row = new_row[entry_row]
    entry_order = np.argsort(entry_row, kind="stable")

    pwd = np.concatenate([s_of, np.full(n - n_aug, -1)])
    labels = _labels(model, pwd, np.concatenate([k_of, np.zeros(n - n_aug, int)]), stopped, ended, n)
    names = _StateNames(model, s_of, k_of, m_of if form == "episodic" else None,
                        ("stopped", "ended") if form == "episodic" else ("stopped",))
    initial = aug(model.initial, 0, 1)
    mdp = MDP.from_rows(row_state[order], row_action[order], entry_row[entry_order],
                        entry_target[entry_order], entry_prob[entry_order],
                        entry_reward[entry_order], n, gamma=ep.gamma, initial=int(initial),
                        labels=labels, state_names=names,
                        action_names=(*model.actions, model.forced_action))
    layers = None
    if form == "episodic":
        layers = forward_layers(mdp, np.arange(n) == initial, ep.max_rounds)
        mdp.labels["reachable"] = layers.any(axis=0)
    else:
        from .graph import reachable
        mdp.labels["reachable"] = reachable(mdp)
    return AugmentedMDP(model=model, reward_set=reward_set, form=form, mdp=mdp,
                        horizon=ep.max_rounds if form == "episodic" else None, pwd=pwd,
                        k=np.concatenate([k_of, np.zeros(n - n_aug, int)]),
                        m=np.concatenate([m_of, np.zeros(n - n_aug, int)]),
                        stopped=stopped, ended=ended, layers=layers,
                        decision_states=dec, successor=successor)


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


def _labels(model, pwd, k, stopped, ended, n) -> dict[str, np.ndarray]:
    masks = model.masks()
    labels = {name: np.where(pwd >= 0, mask[np.maximum(pwd, 0)], False)
              for name, mask in masks.items()}
    labels["stopped"] = np.arange(n) == stopped
    labels["ended"] = np.arange(n) == (ended if ended is not None else -1)
    labels["forced"] = (pwd >= 0) & (k == model.episode.choice_after)
    return labels


def forward_layers(mdp: MDP, start: np.ndarray, horizon: int) -> np.ndarray:
    """``layers[t]``: the states reached from the ``start`` states in exactly t rounds (a sweep
    over the state graph; numpy only, the fast path imports no graph library)."""
    n = mdp.n_states
    targets, probs = mdp._padded_rows
    rows, valid = mdp._padded_groups
    # every state's successors once: sort its entries (n, rows x width) and drop repeats;
    # padding and repeats point at the extra column n, which is never read
    succ = np.where(valid[:, :, None] & (probs[rows] > 0), targets[rows], n).reshape(n, -1)
    succ.sort(axis=1)
    succ[:, 1:][succ[:, 1:] == succ[:, :-1]] = n
    src = np.repeat(np.arange(n), succ.shape[1])
    keep = succ.ravel() < n
    src, dst = src[keep], succ.ravel()[keep]
    layers = np.zeros((horizon + 1, n), dtype=bool)
    layers[0] = start
    for t in range(horizon):
        layers[t + 1, dst[layers[t][src]]] = True
        if t > 0 and np.array_equal(layers[t + 1], layers[t]):
            layers[t + 2:] = layers[t + 1]                  # a fixed point: it stays
            break
    return layers


def _ranges(lengths: np.ndarray) -> np.ndarray:
    """``concatenate([arange(l) for l in lengths])``, vectorised."""
    ends = np.cumsum(lengths)
    return np.arange(ends[-1] if ends.size else 0) - np.repeat(ends - lengths, lengths)
