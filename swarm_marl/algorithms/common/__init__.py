"""What the bundled learners share: checks, torch threads, the paper's SB3 networks, the SB3 training
loop and policy, and the seed-batched machinery.

- :mod:`~swarm_marl.algorithms.common.checks`: one copy of each argument rule (hyperparameters,
  budget, seed, the factory's env);
- :mod:`~swarm_marl.algorithms.common.threads`: torch's thread count for a training run;
- :mod:`~swarm_marl.algorithms.common.networks`: the paper's CNN and output layers as SB3 policies;
- :mod:`~swarm_marl.algorithms.common.episodes`: the episode records of every learner's learning curve;
- :mod:`~swarm_marl.algorithms.common.sb3_training`, :mod:`~swarm_marl.algorithms.common.sb3_learner`,
  :mod:`~swarm_marl.algorithms.common.sb3_policy`: the SB3 learners' training envs, loop, base
  class and saved policy;
- :mod:`~swarm_marl.algorithms.common.seed_batched`: S seeds trained in one loop (stacked
  parameters, replay buffers, records, the learners' base class and policy).
"""
