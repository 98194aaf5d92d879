"""The declared render modes are the ones the install can serve: the checkers pass with and without pygame."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import render_test

import swarm_marl
from swarm_marl import aes_flock_v0, aes_flock_v1
from swarm_marl.envs.rendering import RENDER_MODES, SwarmRenderer

#: Run before swarm_marl is imported: ``import pygame`` then raises ImportError, as on a core install.
NO_PYGAME = "import sys; sys.modules['pygame'] = None\n"


def run_python(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "PYTHONWARNINGS": "error::UserWarning"}
    return subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, env=env, timeout=300)


def test_without_pygame_only_rgb_array_is_declared_and_every_checker_passes():
    code = NO_PYGAME + textwrap.dedent("""
        import warnings
        import gymnasium as gym
        import numpy as np
        from gymnasium.error import DependencyNotInstalled
        from gymnasium.utils.env_checker import check_env
        from pettingzoo.test import api_test, parallel_api_test, render_test
        import swarm_marl
        from swarm_marl import aes_flock_v0, aes_flock_v1

        for module in (aes_flock_v0, aes_flock_v1):
            assert module.parallel_env().metadata["render_modes"] == ["rgb_array"]
            parallel_api_test(module.parallel_env(n_robots=9, render_mode="rgb_array"), num_cycles=5)
            api_test(module.env(n_robots=9, render_mode="rgb_array"), num_cycles=5)
            render_test(lambda render_mode=None: module.env(n_robots=9, render_mode=render_mode))
            human = module.parallel_env(n_robots=9, render_mode="human")  # accepted, as Gymnasium's envs do
            human.reset(seed=0)
            try:
                human.render()
            except DependencyNotInstalled as error:
                assert "swarm_marl[render]" in str(error), error
            else:
                raise AssertionError("render_mode='human' rendered without pygame")
        for env_id in swarm_marl.CENTRALISED_ENV_IDS.values():
            env = gym.make(env_id, n_robots=9)
            assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                check_env(env.unwrapped)  # tries every declared render mode through the env's spec
            assert [str(w.message) for w in caught] == [], [str(w.message) for w in caught]
            rendered = gym.make(env_id, n_robots=9, render_mode="rgb_array")
            rendered.reset(seed=0)
            frame = rendered.render()
            assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8 and (frame != 255).any()
        import sys
        assert sys.modules["pygame"] is None  # nothing found another way to pygame
        print("ok")
    """)
    result = run_python(code)
    assert result.returncode == 0 and result.stdout.splitlines()[-1] == "ok", result.stderr[-3000:]


def test_with_pygame_human_is_declared_too_and_every_checker_passes():
    pytest.importorskip("pygame")
    assert RENDER_MODES == ["rgb_array", "human"]
    for module in (aes_flock_v0, aes_flock_v1):
        assert module.parallel_env().metadata["render_modes"] == ["rgb_array", "human"]
        render_test(lambda render_mode=None, module=module: module.env(n_robots=9, render_mode=render_mode))
    for env_id in swarm_marl.CENTRALISED_ENV_IDS.values():
        check_env(gym.make(env_id, n_robots=9).unwrapped)


def test_frames_do_not_depend_on_pygame(tmp_path):
    # The same picture whether or not pygame is installed: rgb_array never goes through pygame.
    code = NO_PYGAME + textwrap.dedent("""
        import numpy as np, sys
        from swarm_marl import aes_flock_v1
        env = aes_flock_v1.parallel_env(n_robots=16, render_mode="rgb_array")
        env.reset(seed=3, options={"failures": {2: 1}})
        env.step({agent: np.full(3, 0.5, dtype=np.float32) for agent in env.agents})
        np.save(sys.argv[1], env.render())
    """)
    env = aes_flock_v1.parallel_env(n_robots=16, render_mode="rgb_array")
    env.reset(seed=3, options={"failures": {2: 1}})
    env.step({agent: np.full(3, 0.5, dtype=np.float32) for agent in env.agents})
    here = env.render()
    path = tmp_path / "frame.npy"
    result = subprocess.run([sys.executable, "-c", code, str(path)], check=False, capture_output=True, text=True,
                            timeout=300, env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    assert result.returncode == 0, result.stderr[-3000:]
    np.testing.assert_array_equal(np.load(path), here)


def test_a_mode_the_env_does_not_know_is_refused_with_the_declared_ones():
    with pytest.raises(ValueError, match=r"render_mode='ansi' is invalid: expected one of \['rgb_array'"):
        aes_flock_v0.parallel_env(render_mode="ansi")
    with pytest.raises(ValueError, match="render_mode='ansi' is invalid"):
        gym.make(swarm_marl.CENTRALISED_ENV_ID, render_mode="ansi")


def test_human_mode_shows_the_rgb_array_frame_in_the_window():
    pygame = pytest.importorskip("pygame")
    env = aes_flock_v0.parallel_env(n_robots=9, render_mode="human")
    env.reset(seed=1)
    assert env.render() is None
    shown = np.transpose(pygame.surfarray.array3d(env._renderer.window), (1, 0, 2))
    np.testing.assert_array_equal(shown, SwarmRenderer.frame(env.positions, env.headings, env.lattice.bonds,
                                                             _strains(env), ~env.alive))
    env.close()


def _strains(env):
    from swarm_marl.core.metrics import bond_strains

    return bond_strains(env.positions[None], env.lattice)[0]
