"""The paper's centralised TRPO on the AES flocking task, as one readable script (CleanRL style).

    python baselines/trpo_centralised.py                          # the paper's setup: N=100, 270 x 1000 steps
    python baselines/trpo_centralised.py --total-steps 2000 --n-robots 25 --max-cycles 200
    python baselines/trpo_centralised.py --help                   # every flag, with its default

Flow: build the env factory -> train :class:`swarm_marl.algorithms.centralised.PaperTRPO` (sb3-contrib
TRPO with the paper's CNN and a sigmoid-bounded Gaussian; all hyperparameters are flags) -> evaluate the deterministic
policy with :func:`swarm_marl.rollout.run_episode` on held-out initial states -> save the policy,
the learning curve and the evaluation under ``--output-dir``.

Seeds: ``--seed`` seeds torch, numpy and Python's ``random`` (SB3's ``set_random_seed``, inside
``train``) and, through ``swarm_marl.seeding.training_seeds``, the training envs (all >= 2**31). The
evaluation seeds ``--eval-seed + k`` lie below 2**31, so they are never training states.
"""

from __future__ import annotations

from dataclasses import dataclass

from _cli import PrintingCallback, evaluate_and_save, parse_args
from swarm_marl.algorithms.centralised import PaperTRPO

import swarm_marl


@dataclass
class Args:
    seed: int = 0
    """seed of the run (torch, numpy, and the training envs' seeds derived from it)"""
    total_steps: int = PaperTRPO.default_total_steps
    """training budget in environment steps (control steps of the swarm)"""
    n_robots: int = 100
    """number of robots N"""
    max_cycles: int = 1000
    """control steps per episode"""
    preset: str = "trpo"
    """action bounds and reward weights: "ddpg" or "trpo"."""
    eval_seed: int = 1_000_000
    """first held-out evaluation seed (below 2**31, so never a training seed)"""
    eval_episodes: int = 3
    """evaluation episodes, seeds eval_seed, eval_seed + 1, ..."""
    output_dir: str = "runs/trpo_centralised"
    """where the policy, learning_curve.csv and evaluation.json are written"""
    print_every: int = 1
    """print every n-th training episode"""


def main(argv: list[str] | None = None) -> dict:
    args, algorithm = parse_args(Args, PaperTRPO, argv, description=__doc__.splitlines()[0])
    env_options = {"n_robots": args.n_robots, "max_cycles": args.max_cycles, "preset": args.preset}

    # 1. The env factory: the learner builds its training envs from it.
    def make_env() -> swarm_marl.AESFlockCentralisedEnv:
        return swarm_marl.AESFlockCentralisedEnv(**env_options)

    # 2. Train through the plug-in API (what the benchmark harness does too).
    callback = PrintingCallback(args.print_every)
    policy = algorithm.train(make_env, args.total_steps, args.seed, callback)

    # 3. Evaluate the deterministic policy on held-out initial states.
    # 4. Save: the policy (policy.json + weights.pt, no pickle), the curve, the evaluation.
    return evaluate_and_save(policy, algorithm, args, env_options, callback.records)


if __name__ == "__main__":
    main()
