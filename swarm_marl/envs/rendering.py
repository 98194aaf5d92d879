"""Optional rendering of one swarm with pygame, imported only when ``render()`` is first called.

Robots are drawn as triangles pointing along their heading, bonds as lines whose colour shows their
strain (grey at rest, red stretched, blue compressed). Failed robots (robot failures) are drawn
grey and crossed out; a vanished robot's bonds are not drawn. The view follows the swarm's
centroid and scales to fit it.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

WINDOW_SIZE = 600
BACKGROUND = (255, 255, 255)
ROBOT_COLOUR = (30, 90, 200)
FAILED_COLOUR = (150, 150, 150)
CROSS_COLOUR = (60, 60, 60)


class SwarmRenderer:
    """Draws frames with pygame; opens a window, titled ``caption``, only in "human" mode."""

    def __init__(self, mode: str, fps: int, caption: str = "swarm_marl") -> None:
        try:
            import pygame
        except ImportError as error:  # pragma: no cover - depends on the environment
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                'pygame is needed for rendering: pip install "swarm_marl[render]"'
            ) from error
        self.pygame = pygame
        self.mode = mode
        self.fps = fps
        self.window: Any = None  # a pygame Surface in "human" mode
        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode((WINDOW_SIZE, WINDOW_SIZE))
            pygame.display.set_caption(caption)
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface((WINDOW_SIZE, WINDOW_SIZE))

    def draw(self, positions: np.ndarray, headings: np.ndarray, bonds: np.ndarray, strains: np.ndarray,
             failed: np.ndarray | None = None) -> np.ndarray | None:
        """A frame; ``failed`` (N,) bool marks the robots drawn grey and crossed (None: none)."""
        pygame = self.pygame
        if failed is None:
            failed = np.zeros(len(positions), dtype=bool)
        surface = self.surface
        surface.fill(BACKGROUND)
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
            pygame.draw.line(surface, colour, screen[i], screen[j], 1)
        size = max(4.0, min(12.0, scale * 1.5))
        for (x, y), heading, down in zip(screen, np.nan_to_num(headings), failed):
            c, s = np.cos(heading), -np.sin(heading)  # screen y points down
            tip = (x + size * c, y + size * s)
            left = (x - 0.6 * size * c - 0.5 * size * s, y - 0.6 * size * s + 0.5 * size * c)
            right = (x - 0.6 * size * c + 0.5 * size * s, y - 0.6 * size * s - 0.5 * size * c)
            pygame.draw.polygon(surface, FAILED_COLOUR if down else ROBOT_COLOUR, [tip, left, right])
            if down:
                arm = 0.7 * size
                pygame.draw.line(surface, CROSS_COLOUR, (x - arm, y - arm), (x + arm, y + arm), 2)
                pygame.draw.line(surface, CROSS_COLOUR, (x - arm, y + arm), (x + arm, y - arm), 2)
        if self.mode == "human":
            self.window.blit(surface, (0, 0))
            pygame.event.pump()
            pygame.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(pygame.surfarray.array3d(surface), (1, 0, 2)).astype(np.uint8)

    def close(self) -> None:
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


def render_swarm(renderer: SwarmRenderer | None, episode: Any, mode: str, fps: int) -> tuple[SwarmRenderer, np.ndarray | None]:
    """Draw the episode's current swarm; creates the renderer on first use."""
    from swarm_marl.core.metrics import bond_strains

    if renderer is None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        renderer = SwarmRenderer(mode, fps, episode.config.task_spec.ids.caption)
    state = episode.state
    if state is None:
        from gymnasium.error import ResetNeeded

        raise ResetNeeded("Cannot call render() before calling reset()")
    bonds = episode.lattice.bonds
    strains = bond_strains(state.positions, episode.lattice)[0]
    failed = ~np.asarray(episode.alive)
    if failed.any() and episode.config.failure_mode == "vanish":  # a vanished robot's bonds are cut
        kept = ~(failed[bonds[:, 0]] | failed[bonds[:, 1]])
        bonds, strains = bonds[kept], strains[kept]
    return renderer, renderer.draw(state.positions[0], state.headings[0], bonds, strains, failed)
