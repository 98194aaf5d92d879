"""Rendering of one swarm: frames drawn with Pillow, a window (``"human"``) with pygame.

Robots are drawn as triangles pointing along their heading, bonds as lines whose colour shows their
strain (grey at rest, red stretched, blue compressed). Failed robots (robot failures) are drawn
grey and crossed out; a vanished robot's bonds are not drawn. The view follows the swarm's
centroid and scales to fit it.

Frames are drawn with Pillow, which every install has (it is a dependency of matplotlib), so
``"rgb_array"`` works on the core install and the frame is the same with or without pygame.
``"human"`` shows those frames in a pygame window; it is declared (:data:`RENDER_MODES`) only where
pygame can be imported, so Gymnasium's ``check_env`` and PettingZoo's ``render_test``, which try
every declared mode, pass on a core install. pygame is imported only when a window is opened.
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any

import numpy as np

WINDOW_SIZE = 600
BACKGROUND = (255, 255, 255)
ROBOT_COLOUR = (30, 90, 200)
FAILED_COLOUR = (150, 150, 150)
CROSS_COLOUR = (60, 60, 60)


def pygame_available() -> bool:
    """Whether pygame can be found, without importing it (None where ``sys.modules["pygame"]`` is None)."""
    try:
        return importlib.util.find_spec("pygame") is not None
    except (ImportError, ValueError):  # a broken parent package or a module without a spec
        return False


#: The render modes this install can serve: ``"rgb_array"`` always, ``"human"`` where pygame is installed.
RENDER_MODES: list[str] = ["rgb_array", "human"] if pygame_available() else ["rgb_array"]


def check_render_mode(render_mode: str | None, declared: list[str]) -> None:
    """Refuse a render mode the envs do not know.

    ``"human"`` is accepted without pygame, as Gymnasium's own envs accept it: the first ``render()``
    raises ``DependencyNotInstalled`` naming the extra. PettingZoo's ``render_test`` builds its env with
    ``render_mode="human"`` before it reads the declared modes, so refusing it here would fail that
    checker on the core install, where only ``"rgb_array"`` is declared and tried.
    """
    if render_mode is not None and render_mode not in ("rgb_array", "human"):
        raise ValueError(f"render_mode={render_mode!r} is invalid: expected one of {declared}")


class SwarmRenderer:
    """Draws frames with Pillow; in "human" mode shows them in a pygame window titled ``caption``."""

    def __init__(self, mode: str, fps: int, caption: str = "swarm_marl") -> None:
        self.mode = mode
        self.fps = fps
        self.window: Any = None  # a pygame Surface in "human" mode
        if mode == "human":
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            try:
                import pygame
            except ImportError as error:
                from gymnasium.error import DependencyNotInstalled

                raise DependencyNotInstalled(
                    'pygame is needed for render_mode="human": pip install "swarm_marl[render]"'
                ) from error
            self.pygame = pygame
            pygame.display.init()
            self.window = pygame.display.set_mode((WINDOW_SIZE, WINDOW_SIZE))
            pygame.display.set_caption(caption)
            self.clock = pygame.time.Clock()

    def draw(self, positions: np.ndarray, headings: np.ndarray, bonds: np.ndarray, strains: np.ndarray,
             failed: np.ndarray | None = None) -> np.ndarray | None:
        """A frame; ``failed`` (N,) bool marks the robots drawn grey and crossed (None: none)."""
        frame = self.frame(positions, headings, bonds, strains, failed)
        if self.mode == "human":
            pygame = self.pygame
            pygame.surfarray.blit_array(self.window, np.transpose(frame, (1, 0, 2)))
            pygame.event.pump()
            pygame.display.flip()
            self.clock.tick(self.fps)
            return None
        return frame

    @staticmethod
    def frame(positions: np.ndarray, headings: np.ndarray, bonds: np.ndarray, strains: np.ndarray,
              failed: np.ndarray | None = None) -> np.ndarray:
        """The (WINDOW_SIZE, WINDOW_SIZE, 3) uint8 picture of the swarm (Pillow only)."""
        from PIL import Image, ImageDraw

        if failed is None:
            failed = np.zeros(len(positions), dtype=bool)
        image = Image.new("RGB", (WINDOW_SIZE, WINDOW_SIZE), BACKGROUND)
        pen = ImageDraw.Draw(image)
        finite = np.isfinite(positions).all(axis=1)
        centre = positions[finite].mean(axis=0) if finite.any() else np.zeros(2)
        extent = np.abs(positions[finite] - centre).max() if finite.any() else 1.0
        scale = 0.42 * WINDOW_SIZE / max(extent, 1.0)

        def to_screen(points: np.ndarray) -> np.ndarray:
            screen = (points - centre) * scale
            return np.stack([WINDOW_SIZE / 2 + screen[..., 0], WINDOW_SIZE / 2 - screen[..., 1]], axis=-1)

        screen = np.nan_to_num(to_screen(positions), posinf=1e6, neginf=-1e6).clip(-1e6, 1e6)
        for (i, j), strain in zip(bonds, strains):
            level = int(min(abs(strain) * 500.0, 200.0)) if np.isfinite(strain) else 200
            colour = (200, 200 - level, 200 - level) if strain > 0 else (200 - level, 200 - level, 200)
            pen.line([tuple(screen[i]), tuple(screen[j])], fill=colour, width=1)
        size = max(4.0, min(12.0, scale * 1.5))
        for (x, y), heading, down in zip(screen, np.nan_to_num(headings), failed):
            c, s = np.cos(heading), -np.sin(heading)  # screen y points down
            tip = (x + size * c, y + size * s)
            left = (x - 0.6 * size * c - 0.5 * size * s, y - 0.6 * size * s + 0.5 * size * c)
            right = (x - 0.6 * size * c + 0.5 * size * s, y - 0.6 * size * s - 0.5 * size * c)
            pen.polygon([tip, left, right], fill=FAILED_COLOUR if down else ROBOT_COLOUR)
            if down:
                arm = 0.7 * size
                pen.line([(x - arm, y - arm), (x + arm, y + arm)], fill=CROSS_COLOUR, width=2)
                pen.line([(x - arm, y + arm), (x + arm, y - arm)], fill=CROSS_COLOUR, width=2)
        return np.asarray(image, dtype=np.uint8).copy()

    def close(self) -> None:
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


def render_swarm(renderer: SwarmRenderer | None, episode: Any, mode: str, fps: int) -> tuple[SwarmRenderer, np.ndarray | None]:
    """Draw the episode's current swarm; creates the renderer on first use."""
    from swarm_marl.core.metrics import bond_strains

    state = episode.state
    if state is None:
        from gymnasium.error import ResetNeeded

        raise ResetNeeded("Cannot call render() before calling reset()")
    if renderer is None:
        renderer = SwarmRenderer(mode, fps, episode.config.task_spec.ids.caption)
    bonds = episode.lattice.bonds
    strains = bond_strains(state.positions, episode.lattice)[0]
    failed = ~np.asarray(episode.alive)
    if failed.any() and episode.config.failure_mode == "vanish":  # a vanished robot's bonds are cut
        kept = ~(failed[bonds[:, 0]] | failed[bonds[:, 1]])
        bonds, strains = bonds[kept], strains[kept]
    return renderer, renderer.draw(state.positions[0], state.headings[0], bonds, strains, failed)
