"""The paper's protocol (Yuan et al. 2021, Sections 3.3-3.4) around the compiled loops.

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

from dataclasses import dataclass, field

import numpy as np

from ..mdp.errors import OptionError, check_float, check_int
from ..mdp.parallel import worker_pool
from ..pwd.forms import EpisodicModel
from . import loops
from .arrays import SimArrays, sim_arrays
from .contract import (
    COUNTER,
    ENDED,
    IDX,
    LIVE,
    N_TRAJ,
    OUT_CHANGE,
    OUT_CONTINUE,
    OUT_STOP,
    STOPPED,
    VARIANTS,
)

MAX_COUNT = 10**7        # any count setting; larger ones are typos, not studies
MAX_SESSIONS = 10**8     # training sessions of one run (the paper's protocol has 45,000)


@dataclass(frozen=True)
class ProtocolSettings:
    """The paper's protocol settings (Section 3.3); the defaults are the paper's."""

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
        """Raise :class:`~rtplan.mdp.errors.OptionError` for the first setting out of its domain."""
        for name in ("epochs", "episodes", "greedy_runs", "top", "top_runs"):
            check_int(name, getattr(self, name), 1, MAX_COUNT)
        check_int("greedy_after", self.greedy_after, 1, self.episodes)
        check_int("trajectories", self.trajectories, 0, MAX_COUNT)
        check_int("last_n", self.last_n, 1, self.epochs * self.episodes)
        check_float("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_float("epsilon", self.epsilon, 0.0, 1.0)
        if self.epochs * self.episodes > MAX_SESSIONS:
            raise OptionError("epochs", self.epochs, f"x {self.episodes} episodes is more than "
                              f"{MAX_SESSIONS:.0e} training sessions")


@dataclass(frozen=True, eq=False)
class Candidate:
    """One of the strategies most often greedy at the end, and its Monte Carlo returns."""

    policy: np.ndarray            # (S, K) action ids (and a column of offers, if any)
    count: int                    # how often it was greedy in the last sessions
    mean_return: float
    mean_discounted: float


@dataclass(frozen=True, eq=False)
class ProtocolResult:
    """One seed's run. Arrays over epochs have length ``settings.epochs``; strategies are
    (PwD state, k) arrays of learnable action ids, with a column ``k = choice_after`` of
    offers where the robot chooses the trigger kind (``SimArrays.policy_width``)."""

    variant: str
    seed: int
    settings: ProtocolSettings
    q: np.ndarray
    offers: np.ndarray              # (S, offers): the learned values of the offers
    train_returns: np.ndarray       # (epochs, episodes, 2): undiscounted, discounted
    greedy_returns: np.ndarray      # (epochs, 2)
    random_returns: np.ndarray      # (epochs, 2)
    qsum: np.ndarray                # (epochs,)
    greedy_policies: np.ndarray     # (epochs, S, K)
    last_policies: np.ndarray       # (last_n, S, K)
    candidates: list[Candidate]
    best: Candidate                 # pi*'
    trajectories: np.ndarray        # (n, horizon, N_TRAJ), rows TRAJ_FIELDS, -1 padded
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


def check_variant(variant: str) -> int:
    """The loops' code of a learner's name (an :class:`~rtplan.mdp.errors.OptionError` if none)."""
    if variant not in VARIANTS:
        raise OptionError("variant", variant, f"is not a learner (one of {', '.join(VARIANTS)})")
    return VARIANTS[variant]


def q_rows(sim: SimArrays, variant: int, boot_ended: bool = False) -> np.ndarray:
    """The Q row of every state for ``variant``: where a decision reads and a target that lands
    there bootstraps; -1 where the target is 0.

    Q is over PwD states (REVISED, STANDARD) or (PwD state, k) (COUNTER). The target is 0 past
    ``stopped``; past ``ended`` too unless ``boot_ended``, which bootstraps from NR-Neu-No at
    k = 0, as if the session went on with a new trigger. For COUNTER a forced state has no row:
    a target lands there only at truncation, with no decision state to bootstrap from.
    """
    K = sim.choice_after
    live = sim.env.kind == LIVE
    rows = np.where(live, sim.env.pwd * K + sim.env.k if variant == COUNTER else sim.env.pwd, -1)
    if variant == COUNTER:
        rows[sim.env.forced_row >= 0] = -1
    if boot_ended:
        rows[sim.env.kind == ENDED] = sim.reset * K if variant == COUNTER else sim.reset
    return rows.astype(IDX)


def check_seed(seed: int) -> int:
    """A seed: a whole number from 0 to 2**63 - 1 (what numpy's SeedSequence takes)."""
    return check_int("seed", seed, 0, 2**63 - 1)


def streams(seed: int) -> tuple[np.ndarray, int]:
    """Independent training and evaluation streams for a seed: the training stream's state,
    and the seed of the evaluation's run (whose session i draws from its own stream)."""
    check_seed(seed)
    train, evaluation = np.random.SeedSequence(seed).spawn(2)
    return (train.generate_state(1, dtype=np.uint64).copy(),
            int(evaluation.generate_state(1, dtype=np.uint64)[0]))


def play(sim: SimArrays, policy: np.ndarray | None, n: int, seed: int, first: int = 0,
         record: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Sessions ``first .. first + n - 1`` of the run with ``seed`` of the strategy
    ``policy[pwd, k]`` (None: uniformly random), by the engine's sampler: their
    (undiscounted, discounted) returns, shape (n, 2), and the first ``record`` sessions'
    rounds, shape (record, horizon, N_TRAJ), rows TRAJ_FIELDS, -1 padded."""
    env = sim.env
    if policy is not None:
        policy = np.asarray(policy)
        shape = (sim.n_pwd, sim.policy_width)
        if policy.shape != shape or policy.dtype.kind not in "iu":
            raise ValueError(f"a strategy is an integer array of shape {shape} (PwD state, k"
                             + (", the offer" if sim.n_offers > 1 else "")
                             + (", the first kind" if sim.n_first > 1 else "") + ")"
                             + f", not {policy.dtype} {policy.shape}")
        K = sim.choice_after
        offers = policy[:, K:K + (1 if sim.n_offers > 1 else 0)]
        firsts = policy[:, sim.policy_width - 1] if sim.n_first > 1 else np.zeros(1, int)
        if policy.size and not (0 <= policy[:, :K].min() and policy[:, :K].max() < sim.n_actions
                                and 0 <= offers.min(initial=0)
                                and offers.max(initial=0) < sim.n_offers
                                and 0 <= firsts.min() and firsts.max() < sim.n_first
                                and (firsts == firsts[0]).all()):
            raise ValueError(f"a strategy's actions lie in 0..{sim.n_actions - 1}"
                             + (f", its offers in 0..{sim.n_offers - 1}" if sim.n_offers > 1
                                else "")
                             + (f", its first kind in 0..{sim.n_first - 1} (the same in every "
                                "row)" if sim.n_first > 1 else ""))
    rows = None if policy is None else loops.policy_rows(env, policy.astype(np.int64))
    returns = np.zeros((n, 2))
    loops.play(env, rows, sim.initial, sim.horizon, sim.gamma, np.uint64(seed), first, returns)
    return returns, _trajectories(sim, policy, min(record, n), seed, first)


def _trajectories(sim: SimArrays, policy: np.ndarray | None, n: int, seed: int,
                  first: int) -> np.ndarray:
    """The first ``n`` sessions' rounds (the same sessions :func:`play` draws), shape (n,
    horizon, N_TRAJ), rows TRAJ_FIELDS, -1 padded; the PwD's answer to the choice read off
    the state it leads to."""
    env = sim.env
    traj = np.full((n, sim.horizon, N_TRAJ), -1, dtype=np.int64)
    if not n:
        return traj
    if policy is None:                     # each of a state's rows alike
        counts = np.diff(env.row_start)
        strategy = np.repeat(1.0 / counts, counts)
    else:
        rows = loops.policy_rows(env, policy.astype(np.int64))
        strategy = np.where(rows < 0, env.row_start[:-1], rows)
    got = sim.sampler.runs(strategy, n, seed, sim.initial, env.over, sim.horizon, sim.gamma,
                           first, record=True, stand=env.stand)
    assert got.session is not None and got.step is not None and got.row is not None \
        and got.entry is not None
    x, x2, row = env.row_state[got.row], env.indices[got.entry], got.row
    A = sim.n_actions
    act = np.minimum(env.row_action[row], A)       # the forced choice, whatever was offered
    outcome = np.where(env.kind[x2] == STOPPED, OUT_STOP,
                       np.where((env.kind[x2] == ENDED) | (env.k[x2] == 0), OUT_CHANGE,
                                OUT_CONTINUE))
    traj[got.session, got.step] = np.stack(
        [got.step, env.pwd[x], env.k[x], act, np.where(act == A, outcome, -1)], axis=1)
    return traj


CHUNKS = 10   # the protocol's epochs run in this many pieces, to pipeline training and evaluation


def run_protocol(aug: EpisodicModel, variant: str, seed: int,
                 settings: ProtocolSettings = ProtocolSettings(),
                 sim: SimArrays | None = None, threads: int = 2) -> ProtocolResult:
    """The paper's whole Q-learning protocol for one seed and one learner.

    Training and the per-epoch evaluations draw from separate streams, and the evaluations of
    an epoch need only its greedy strategy: with ``threads`` >= 2 they run beside the training
    of the next epochs, one piece behind. The numbers are the same either way.

    Parameters
    ----------
    aug : EpisodicModel
        The compiled model the sessions are drawn from.
    variant : {"revised", "standard", "counter-aware"}
        The learner: the paper's Algorithm 1, the forced step credited to no one, or Q over
        (s, k).
    seed : int
        The seed: the same seed gives the same numbers.
    settings : ProtocolSettings
        Epochs, sessions per epoch, alpha, epsilon and the evaluation settings.
    sim : SimArrays, optional
        The compiled model's arrays as the loops take them (built from ``aug`` if not given).
    threads : int
        Threads for the evaluations beside the training.

    Returns
    -------
    ProtocolResult
        The learned Q table, the learning curves and the greedy strategies epoch by epoch.
    """
    settings.validate()
    check_variant(variant)
    sim = sim_arrays(aug) if sim is None else sim
    v = VARIANTS[variant]
    s = settings
    train_rng, eval_seed = streams(seed)
    K, S, E = sim.choice_after, sim.n_pwd, s.epochs
    env, rows = sim.env, q_rows(sim, v, s.boot_ended)
    q = np.zeros((S * K if v == COUNTER else S, sim.n_actions))
    offers = np.zeros((S, sim.n_offers))           # the offers' values, per PwD state
    train, sums = np.zeros((E, s.episodes, 2)), np.zeros((E, s.episodes))
    W = sim.policy_width
    greedy_policies = np.zeros((E, S, W), dtype=np.int64)
    last = np.zeros((s.last_n, S, W), dtype=np.int64)
    greedy, random = np.zeros((E, 2)), np.zeros((E, 2))

    def learn(e0, e1):
        loops.train_epochs(env, rows, v, q, offers, s.alpha, s.epsilon, sim.initial, sim.horizon,
                            sim.gamma, s.greedy_after, E * s.episodes - s.last_n, e0,
                            train_rng, train[e0:e1], sums[e0:e1], greedy_policies[e0:e1], last)

    def evaluate(e0, e1):
        loops.evaluate_epochs(env, greedy_policies[e0:e1], sim.initial, sim.horizon,
                               sim.gamma, s.greedy_runs, s.episodes, np.uint64(eval_seed), e0,
                               greedy[e0:e1], random[e0:e1])

    edges = np.unique(np.linspace(0, E, CHUNKS + 1).astype(int))
    pieces = list(zip(edges[:-1], edges[1:], strict=False))
    if threads < 2:
        for e0, e1 in pieces:
            learn(e0, e1)
            evaluate(e0, e1)
    else:
        # one evaluating thread takes the pieces in order (each epoch's sessions have their
        # numbers in the evaluation's run: any order would draw the same)
        with worker_pool(1) as evaluator:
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
    after = E * (s.greedy_runs + s.episodes)      # the sessions the epochs' evaluations drew
    for c, i in enumerate(order):
        policy = unique[i].reshape(S, W)
        returns, _ = play(sim, policy, s.top_runs, eval_seed, after + c * s.top_runs)
        candidates.append(Candidate(policy=policy, count=int(counts[i]),
                                    mean_return=float(returns[:, 0].mean()),
                                    mean_discounted=float(returns[:, 1].mean())))
    best = max(candidates, key=lambda c: c.mean_return)
    _, trajectories = play(sim, best.policy, s.trajectories, eval_seed,
                           after + len(candidates) * s.top_runs, record=s.trajectories)
    return ProtocolResult(variant=variant, seed=seed, settings=settings, q=q, offers=offers,
                          train_returns=train, greedy_returns=greedy, random_returns=random,
                          qsum=sums.mean(axis=1), greedy_policies=greedy_policies,
                          last_policies=last, candidates=candidates, best=best,
                          trajectories=trajectories)


def run_seeds(aug: EpisodicModel, variant: str, seeds: list[int],
              settings: ProtocolSettings = ProtocolSettings(), threads: int = 2,
              progress=None, sim: SimArrays | None = None) -> list[ProtocolResult]:
    """The protocol for several seeds, in parallel threads (the loops release the GIL); with
    fewer seeds than threads, each seed pipelines its training and evaluation. ``sim``: the
    arrays the sessions sample (default: ``aug``'s; :func:`~rtplan.ql.arrays.perceived_arrays`
    for a learner that acts on perceptions)."""
    settings.validate()
    check_variant(variant)
    check_int("threads", threads, 1, 1024)
    for seed in seeds:
        check_seed(seed)
    sim = sim_arrays(aug) if sim is None else sim
    inner = 2 if len(seeds) < threads else 1
    with worker_pool(threads) as pool:
        futures = [pool.submit(run_protocol, aug, variant, s, settings, sim, inner)
                   for s in seeds]
        results = []
        for f in futures:
            results.append(f.result())
            if progress is not None:
                progress(1)
    return results
