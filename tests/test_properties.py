"""Property-based tests: over random configurations and action sequences, observations stay finite
and inside their spaces, rewards stay finite, and the exposed state is consistent: after the reset
and after every step, the last one (a divergence or the truncation) included."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, event, given, settings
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
        # Fast robots and a tight divergence radius end some episodes early, with a non-finite or
        # spread-out state replaced by the last finite one.
        "v0": st.sampled_from([0.02, 2.0]),
        "divergence_factor": st.sampled_from([1000.0, 1.05]),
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

    def check(observations: dict) -> None:
        assert set(observations) == set(env.possible_agents)
        for observation in observations.values():
            assert observation.dtype == np.float32 and np.isfinite(observation).all()
            assert space.contains(observation)
        assert env.state_space.contains(env.state())

    check(observations)
    done = False
    while not done:
        actions = {
            agent: np.array(data.draw(st.lists(action_values, min_size=3, max_size=3)), dtype=np.float32)
            for agent in env.agents
        }
        observations, rewards, terminations, truncations, _ = env.step(actions)
        check(observations)
        assert all(np.isfinite(r) for r in rewards.values())
        done = all(terminations.values()) or all(truncations.values())
    event("ended by divergence" if all(terminations.values()) else "ended by truncation")


@PROPERTY_SETTINGS
@given(options=configurations, seed=st.integers(0, 2**31 - 1), data=st.data())
def test_centralised_env_observations_stay_in_their_space(options, seed, data):
    options = {**options, "reward_mode": "team"}
    env = AESFlockCentralisedEnv(**options)
    observation, _ = env.reset(seed=seed)
    assert env.observation_space.contains(observation)
    done = False
    while not done:
        action = np.array(data.draw(st.lists(action_values, min_size=3, max_size=3)))
        observation, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(observation)
        assert np.isfinite(reward)
        assert reward == info["reward_total"]
        done = terminated or truncated
    event("ended by divergence" if terminated else "ended by truncation")
