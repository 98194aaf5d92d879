"""``example_v0``: a third-party task, task v1's dynamics, observations and episode rules with its
own reward weights.

The reward is v1's ``-w_force F_unit + w_polarisation psi`` with the weights of the one preset,
"example": a weaker force penalty and a stronger pull towards alignment than v1's (10, 3), over v1's
action box (1, 100, 2). Installed (``pip install examples/third_party_task``), the entry point in
``pyproject.toml`` registers it, and swarm_marl publishes it everywhere a task of its own is:

    import gymnasium as gym
    import pettingzoo
    import swarm_marl
    from swarm_marl import example_v0                      # PettingZoo-style factories
    env = example_v0.parallel_env(n_robots=25)
    centralised = gym.make("swarm_marl/Example-v0")        # and gym.make_vec(..., vectorization_mode="vector_entry_point")
    robots = pettingzoo.make("parallel", "swarm_marl/ExampleRobots-v0")
    config = swarm_marl.AESFlockConfig(task="example_v0")  # suites: [env] task = "example_v0"
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from swarm_marl.tasks.v1 import TaskV1, V1Preset

PRESETS: Mapping[str, V1Preset] = MappingProxyType({
    "example": V1Preset("example", (1.0, 100.0, 2.0), w_force=4.0, w_polarisation=6.0),
})


class ExampleTask(TaskV1):
    """Task v1 with the preset "example" (see the module docstring)."""

    name = "example_v0"
    presets = PRESETS
    default_preset = "example"


TASK = ExampleTask()
