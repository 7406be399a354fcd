"""The paper's protocol (Yuan et al. 2021, Sections 3.3-3.4) around the compiled kernel.

For one seed: ``epochs`` x ``episodes`` epsilon-greedy training sessions from NR-Neu-No. Each
epoch records the mean return of its training sessions, of the random strategy (as many
sessions), and of "greedy QL" (the greedy strategy after the 10th session of the epoch, run 40
times), plus the Q-table sum averaged over the epoch and its relative change. The greedy
strategy after each of the last 600 sessions is kept; the five most frequent are run 1000 times
each, and the best is the final strategy pi*'. pi*' is then run 20 times and those sessions
are kept (the paper's Table 2).

"Return" is the undiscounted sum of a session's rewards; the discounted one is kept beside it.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..compile import AugmentedMDP
from . import kernel
from .arrays import ENDED, IDX, LIVE, SimArrays, sim_arrays


@dataclass(frozen=True)
class ProtocolSettings:
    epochs: int = 1500
    episodes: int = 30
    alpha: float = 0.05
    epsilon: float = 0.1
    greedy_after: int = 10          # "the temporal policy suggested at the 10th episode"
    greedy_runs: int = 40           # "... apply it to run 40 experiments"
    last_n: int = 600               # "all the optimal policies suggested in the last 600 episodes"
    top: int = 5                    # "the top five policies mostly suggested"
    top_runs: int = 1000            # "... to run 1000 experiments"
    trajectories: int = 20          # "we conduct 20 experiments with pi*'"
    boot_ended: bool = False        # bootstrap when the triggers run out (default: terminal)

    def validate(self) -> None:
        for name in ("epochs", "episodes", "greedy_runs", "top", "top_runs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")
        if not 1 <= self.greedy_after <= self.episodes:
            raise ValueError("greedy_after must lie in 1..episodes")
        if self.trajectories < 0:
            raise ValueError("trajectories must be at least 0")
        if not 1 <= self.last_n <= self.epochs * self.episodes:
            raise ValueError("last_n must lie in 1..epochs*episodes")
        if not (0 < self.alpha <= 1 and 0 <= self.epsilon <= 1):
            raise ValueError("alpha must lie in (0, 1] and epsilon in [0, 1]")


@dataclass(frozen=True, eq=False)
class Candidate:
    policy: np.ndarray            # (S, K) action ids
    count: int                    # how often it was greedy in the last sessions
    mean_return: float
    mean_discounted: float


@dataclass(frozen=True, eq=False)
class ProtocolResult:
    """One seed's run. Arrays over epochs have length ``settings.epochs``; strategies are
    (PwD state, k) arrays of learnable action ids."""

    variant: str
    seed: int
    settings: ProtocolSettings
    q: np.ndarray
    train_returns: np.ndarray       # (epochs, episodes, 2): undiscounted, discounted
    greedy_returns: np.ndarray      # (epochs, 2)
    random_returns: np.ndarray      # (epochs, 2)
    qsum: np.ndarray                # (epochs,)
    greedy_policies: np.ndarray     # (epochs, S, K)
    last_policies: np.ndarray       # (last_n, S, K)
    candidates: list[Candidate]
    best: Candidate                 # pi*'
    trajectories: np.ndarray        # (n, horizon, 5), rows kernel.TRAJ_FIELDS, -1 padded
    extra: dict = field(default_factory=dict)

    @property
    def qsum_change(self) -> np.ndarray:
        """Relative change of the epoch's Q-value sum (the paper's "Q-value update")."""
        prev = self.qsum[:-1]
        change = np.abs(np.diff(self.qsum)) / np.where(prev == 0, 1.0, np.abs(prev))
        return np.concatenate([[np.nan], change])

    @property
    def distinct_last(self) -> int:
        """How many different greedy strategies the last sessions produced."""
        return len(np.unique(self.last_policies.reshape(len(self.last_policies), -1), axis=0))


def env_tuple(sim: SimArrays) -> tuple:
    """The arrays the kernel reads, in its order (:mod:`rtplan.ql.kernel`)."""
    return (sim.indptr, sim.indices, sim.keep, sim.alias, sim.entry_reward, sim.action_rows,
            sim.forced_row, sim.row_action, sim.pwd, sim.k, sim.kind)


def q_rows(sim: SimArrays, variant: int, boot_ended: bool = False) -> np.ndarray:
    """The Q row of every state for ``variant``: where a decision reads and a target that lands
    there bootstraps; -1 where the target is 0.

    Q is over PwD states (REVISED, STANDARD) or (PwD state, k) (COUNTER). The target is 0 past
    ``stopped``; past ``ended`` too unless ``boot_ended``, which bootstraps from NR-Neu-No at
    k = 0, as if the session went on with a new trigger. For COUNTER a forced state has no row:
    a target lands there only at truncation, with no decision state to bootstrap from.
    """
    K = sim.choice_after
    live = sim.kind == LIVE
    rows = np.where(live, sim.pwd * K + sim.k if variant == kernel.COUNTER else sim.pwd, -1)
    if variant == kernel.COUNTER:
        rows[sim.forced_row >= 0] = -1
    if boot_ended:
        rows[sim.kind == ENDED] = sim.reset * K if variant == kernel.COUNTER else sim.reset
    return rows.astype(IDX)


def streams(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Independent training and evaluation stream states for a seed."""
    train, evaluation = np.random.SeedSequence(seed).spawn(2)
    return (train.generate_state(1, dtype=np.uint64).copy(),
            evaluation.generate_state(1, dtype=np.uint64).copy())


def play(sim: SimArrays, policy: np.ndarray | None, n: int, rng: np.ndarray,
         record: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` sessions of the strategy ``policy[pwd, k]`` (None: uniformly random) on the
    evaluation stream ``rng``: their (undiscounted, discounted) returns, shape (n, 2), and the
    first ``record`` sessions' rounds, shape (record, horizon, 5), rows kernel.TRAJ_FIELDS,
    -1 padded."""
    env = env_tuple(sim)
    if policy is not None:
        policy = np.asarray(policy)
        shape = (sim.n_pwd, sim.choice_after)
        if policy.shape != shape or policy.dtype.kind not in "iu":
            raise ValueError(f"a strategy is an integer array of shape {shape} (PwD state, k), "
                             f"not {policy.dtype} {policy.shape}")
        if policy.size and not (0 <= policy.min() and policy.max() < sim.n_actions):
            raise ValueError(f"a strategy's actions lie in 0..{sim.n_actions - 1}")
    rows = None if policy is None else kernel.policy_rows(env, policy.astype(np.int64))
    returns = np.zeros((n, 2))
    traj = np.full((min(record, n), sim.horizon, 5), -1, dtype=np.int64)
    kernel.play(env, rows, sim.initial, sim.horizon, sim.gamma, rng, returns,
                traj if record else None)
    return returns, traj


CHUNKS = 10   # the protocol's epochs run in this many pieces, to pipeline training and evaluation


def run_protocol(aug: AugmentedMDP, variant: str, seed: int,
                 settings: ProtocolSettings = ProtocolSettings(),
                 sim: SimArrays | None = None, threads: int = 2) -> ProtocolResult:
    """The whole protocol for one seed and one variant ("revised", "standard",
    "counter-aware").

    Training and the per-epoch evaluations draw from separate streams, and the evaluations of
    an epoch need only its greedy strategy: with ``threads`` >= 2 they run beside the training
    of the next epochs, one piece behind. The numbers are the same either way."""
    settings.validate()
    if variant not in kernel.VARIANTS:
        raise ValueError(f"unknown variant {variant!r} (one of {', '.join(kernel.VARIANTS)})")
    sim = sim_arrays(aug) if sim is None else sim
    v = kernel.VARIANTS[variant]
    s = settings
    train_rng, eval_rng = streams(seed)
    K, S, E = sim.choice_after, sim.n_pwd, s.epochs
    env, rows = env_tuple(sim), q_rows(sim, v, s.boot_ended)
    q = np.zeros((S * K if v == kernel.COUNTER else S, sim.n_actions))
    train, sums = np.zeros((E, s.episodes, 2)), np.zeros((E, s.episodes))
    greedy_policies = np.zeros((E, S, K), dtype=np.int64)
    last = np.zeros((s.last_n, S, K), dtype=np.int64)
    greedy, random = np.zeros((E, 2)), np.zeros((E, 2))

    def learn(e0, e1):
        kernel.train_epochs(env, rows, v, q, s.alpha, s.epsilon, sim.initial, sim.horizon,
                            sim.gamma, s.greedy_after, E * s.episodes - s.last_n, e0,
                            train_rng, train[e0:e1], sums[e0:e1], greedy_policies[e0:e1], last)

    def evaluate(e0, e1):
        kernel.evaluate_epochs(env, greedy_policies[e0:e1], sim.initial, sim.horizon,
                               sim.gamma, s.greedy_runs, s.episodes, eval_rng, greedy[e0:e1],
                               random[e0:e1])

    edges = np.unique(np.linspace(0, E, CHUNKS + 1).astype(int))
    pieces = list(zip(edges[:-1], edges[1:]))
    if threads < 2:
        for e0, e1 in pieces:
            learn(e0, e1)
            evaluate(e0, e1)
    else:
        # one evaluating thread takes the pieces in order: the evaluation stream is read in
        # the same order as above
        with ThreadPoolExecutor(max_workers=1) as evaluator:
            done = []
            for e0, e1 in pieces:
                learn(e0, e1)
                done.append(evaluator.submit(evaluate, e0, e1))
            for f in done:
                f.result()

    flat = last.reshape(len(last), -1)
    unique, counts = np.unique(flat, axis=0, return_counts=True)
    order = np.lexsort((np.arange(len(counts)), -counts))[:s.top]   # most frequent first
    candidates = []
    for i in order:
        policy = unique[i].reshape(S, K)
        returns, _ = play(sim, policy, s.top_runs, eval_rng)
        candidates.append(Candidate(policy, int(counts[i]), float(returns[:, 0].mean()),
                                    float(returns[:, 1].mean())))
    best = max(candidates, key=lambda c: c.mean_return)
    _, trajectories = play(sim, best.policy, s.trajectories, eval_rng, record=s.trajectories)
    return ProtocolResult(variant, seed, settings, q, train, greedy, random, sums.mean(axis=1),
                          greedy_policies, last, candidates, best, trajectories)


def run_seeds(aug: AugmentedMDP, variant: str, seeds: list[int],
              settings: ProtocolSettings = ProtocolSettings(), threads: int = 2,
              progress=None) -> list[ProtocolResult]:
    """The protocol for several seeds, in parallel threads (the kernel releases the GIL); with
    fewer seeds than threads, each seed pipelines its training and evaluation."""
    sim = sim_arrays(aug)
    inner = 2 if len(seeds) < threads else 1
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        futures = [pool.submit(run_protocol, aug, variant, s, settings, sim, inner)
                   for s in seeds]
        results = []
        for f in futures:
            results.append(f.result())
            if progress is not None:
                progress(1)
    return results
