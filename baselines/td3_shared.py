"""Parameter-shared TD3 on the per-robot AES flocking task (SuperSuit -> SB3), as one readable script (CleanRL style).

    python baselines/td3_shared.py                          # N=100, 100 x 1000 steps, as centralised DDPG
    python baselines/td3_shared.py --total-steps 2000 --n-robots 25 --max-cycles 200
    python baselines/td3_shared.py --help                   # every flag, with its default

Flow: build the env factory -> train :class:`swarm_marl.algorithms.decentralised.SharedTD3` (SB3 TD3,
one network shared by all robots: the counterpart of centralised DDPG; all hyperparameters are flags) -> evaluate the deterministic
policy with :func:`swarm_marl.rollout.run_episode` on held-out initial states -> save the policy,
the learning curve and the evaluation under ``--output-dir``.

Seeds: ``--seed`` seeds torch, numpy and Python's ``random`` (SB3's ``set_random_seed``, inside
``train``) and, through ``swarm_marl.seeding.training_seeds``, the training envs (all >= 2**31). The
evaluation seeds ``--eval-seed + k`` lie below 2**31, so they are never training states.
"""

from __future__ import annotations

from dataclasses import dataclass

from _cli import PrintingCallback, evaluate_and_save, parse_args
from swarm_marl.algorithms.decentralised import SharedTD3

from swarm_marl import aes_flock_v0


@dataclass
class Args:
    seed: int = 0
    """seed of the run (torch, numpy, and the training envs' seeds derived from it)"""
    total_steps: int = SharedTD3.default_total_steps
    """training budget in environment steps (control steps of the swarm)"""
    n_robots: int = 100
    """number of robots N"""
    max_cycles: int = 1000
    """control steps per episode"""
    preset: str = "ddpg"
    """action bounds and reward weights: "ddpg" or "trpo"."""
    eval_seed: int = 1_000_000
    """first held-out evaluation seed (below 2**31, so never a training seed)"""
    eval_episodes: int = 3
    """evaluation episodes, seeds eval_seed, eval_seed + 1, ..."""
    output_dir: str = "runs/td3_shared"
    """where the policy, learning_curve.csv and evaluation.json are written"""
    print_every: int = 1
    """print every n-th training episode"""


def main(argv: list[str] | None = None) -> dict:
    args, algorithm = parse_args(Args, SharedTD3, argv, description=__doc__.splitlines()[0])
    env_options = {"n_robots": args.n_robots, "max_cycles": args.max_cycles, "preset": args.preset}

    # 1. The env factory: the learner builds its training envs from it.
    def make_env() -> aes_flock_v0.AESFlockEnv:
        return aes_flock_v0.parallel_env(**env_options)

    # 2. Train through the plug-in API (what the benchmark harness does too).
    callback = PrintingCallback(args.print_every)
    policy = algorithm.train(make_env, args.total_steps, args.seed, callback)

    # 3. Evaluate the deterministic policy on held-out initial states (every robot acts from its own observation).
    # 4. Save: the policy (policy.json + weights.pt, no pickle), the curve, the evaluation.
    return evaluate_and_save(policy, algorithm, args, env_options, callback.records)


if __name__ == "__main__":
    main()
