"""The one config dataclass: frozen, validated, complete."""

from __future__ import annotations

import dataclasses

import pytest

from swarm_marl.config import CONFIG_DEFAULTS, HAND_TUNED_GAINS, PRESETS, AESFlockConfig, UnknownOptionError


def test_defaults_are_the_papers_setup():
    config = AESFlockConfig()
    assert (config.n_robots, config.lattice, config.spacing, config.cutoff) == (100, "square", 5.0, 7.1)
    assert (config.v0, config.dt, config.max_cycles, config.side) == (0.02, 1.0, 1000, 10)
    assert PRESETS["ddpg"].action_bounds == (1.0, 4.0, 0.1) and PRESETS["trpo"].action_bounds == (2.0, 5.0, 0.1)
    assert HAND_TUNED_GAINS == (1.0, 0.816, 0.181)
    assert CONFIG_DEFAULTS["integrator"] == "semi_implicit"


def test_config_is_frozen_and_replace_validates():
    config = AESFlockConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.n_robots = 5  # type: ignore[misc]
    assert config.replace(n_robots=25).n_robots == 25
    with pytest.raises(ValueError, match="n_robots"):
        config.replace(n_robots=0)
    with pytest.raises(ValueError, match="unknown option"):
        config.replace(robots=3)


def test_side_and_override():
    assert AESFlockConfig(n_robots=101).side == 11 and AESFlockConfig(n_robots=2).side == 2
    config = AESFlockConfig(action_bounds_override=[1, 0.816, 0.181])
    assert config.action_bounds.tolist() == [1.0, 0.816, 0.181]
    with pytest.raises(ValueError, match="action_bounds_override"):
        AESFlockConfig(action_bounds_override=(1.0, -1.0, 0.1))


def test_booleans_are_not_accepted_as_numbers():
    with pytest.raises(ValueError, match="n_robots"):
        AESFlockConfig(n_robots=True)
    with pytest.raises(ValueError, match="v0"):
        AESFlockConfig(v0=True)


def test_unknown_options_raise_one_class_that_is_a_value_and_a_type_error():
    with pytest.raises(UnknownOptionError) as caught:
        AESFlockConfig.from_kwargs(n_robots=9, frameskip=4, zz_top=1)
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, TypeError)
    message = str(caught.value)
    assert "unexpected keyword argument 'frameskip'" in message  # Python's wording, the first unknown name
    assert "unknown option(s) ['frameskip', 'zz_top']" in message and "n_robots" in message


def test_kwarg_probing_wrappers_retry_without_the_unknown_keyword():
    """TorchRL's ``GymEnv`` makes the env with ``frameskip`` and, on a TypeError with Python's
    wording for that keyword, makes it again without."""
    import gymnasium as gym

    import swarm_marl

    def make_like_torchrl(env_id, frame_skip, **kwargs):
        try:
            return gym.make(env_id, frameskip=frame_skip, **kwargs), 1
        except TypeError as err:
            if "unexpected keyword argument 'frameskip'" not in str(err):
                raise
            return gym.make(env_id, **kwargs), frame_skip

    env, wrapper_frame_skip = make_like_torchrl(swarm_marl.CENTRALISED_ENV_ID, 4, n_robots=9)
    assert wrapper_frame_skip == 4 and env.unwrapped.config.n_robots == 9
    with pytest.raises(ValueError, match="unknown option"):  # other unknown names still fail loudly
        make_like_torchrl(swarm_marl.CENTRALISED_ENV_ID, 4, n_robot=9)
