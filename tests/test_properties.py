"""Property-based tests: over random configurations and action sequences, observations stay finite
and inside their spaces, rewards stay finite, and the exposed state is consistent."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm_marl import aes_flock_v0
from swarm_marl.envs.centralised import AESFlockCentralisedEnv

configurations = st.fixed_dictionaries(
    {
        "n_robots": st.integers(2, 40),
        "lattice": st.sampled_from(["square", "hex"]),
        "position_noise": st.floats(0.0, 3.0),
        "substeps": st.integers(1, 3),
        "integrator": st.sampled_from(["semi_implicit", "explicit"]),
        "sensing_noise": st.sampled_from([0.0, 0.05, 1.0]),
        "heading_noise": st.sampled_from([0.0, 0.1]),
        "preset": st.sampled_from(["ddpg", "trpo"]),
        "reward_mode": st.sampled_from(["team", "local"]),
        "image_channels": st.sampled_from([3, 4]),
        "max_cycles": st.integers(1, 30),
    }
)
# Includes values outside [0, 1], which the envs clip.
action_values = st.floats(-2.0, 3.0, allow_nan=False, allow_infinity=False)

PROPERTY_SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY_SETTINGS
@given(options=configurations, seed=st.integers(0, 2**31 - 1), data=st.data())
def test_parallel_env_observations_stay_in_their_spaces(options, seed, data):
    env = aes_flock_v0.parallel_env(**options)
    observations, _ = env.reset(seed=seed)
    space = env.observation_space(env.possible_agents[0])
    done = False
    while not done:
        for observation in observations.values():
            assert observation.dtype == np.float32 and np.isfinite(observation).all()
            assert space.contains(observation)
        state = env.state()
        assert env.state_space.contains(state)
        actions = {
            agent: np.array(data.draw(st.lists(action_values, min_size=3, max_size=3)), dtype=np.float32)
            for agent in env.agents
        }
        observations, rewards, terminations, truncations, _ = env.step(actions)
        assert all(np.isfinite(r) for r in rewards.values())
        done = all(terminations.values()) or all(truncations.values())


@PROPERTY_SETTINGS
@given(options=configurations, seed=st.integers(0, 2**31 - 1), data=st.data())
def test_centralised_env_observations_stay_in_their_space(options, seed, data):
    options = {**options, "reward_mode": "team"}
    env = AESFlockCentralisedEnv(**options)
    observation, _ = env.reset(seed=seed)
    done = False
    while not done:
        assert env.observation_space.contains(observation)
        action = np.array(data.draw(st.lists(action_values, min_size=3, max_size=3)))
        observation, reward, terminated, truncated, info = env.step(action)
        assert np.isfinite(reward)
        assert reward == info["reward_total"]
        done = terminated or truncated
