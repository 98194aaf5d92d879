"""A GIF or MP4 of one evaluation episode of a policy.

The episode is one :func:`swarm_marl.rollout.run_episode` call (the same code that measures every
method) with snapshots every ``every`` steps; each snapshot is drawn with the envs' own renderer
(:class:`swarm_marl.envs.rendering.SwarmRenderer`: robots as triangles, bonds coloured by strain,
failed robots grey and crossed out) and stamped with its step and polarisation. GIFs are written with Pillow (a matplotlib dependency);
MP4 needs imageio with its ffmpeg plugin (``pip install imageio imageio-ffmpeg``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from swarm_marl.api import Policy
from swarm_marl.benchmark.io import atomic_writer
from swarm_marl.rollout import EpisodeResult, run_episode

VIDEO_SUFFIXES = (".gif", ".mp4")


def episode_frames(
    policy: Policy, env_options: Mapping[str, Any], seed: int, every: int = 5
) -> tuple[list[np.ndarray], EpisodeResult]:
    """RGB frames (H, W, 3) uint8 of the episode from ``reset(seed=seed)``, one per ``every`` steps."""
    from PIL import Image, ImageDraw

    from swarm_marl.algorithms import policy_env_options
    from swarm_marl.config import AESFlockConfig
    from swarm_marl.core.lattice import build_lattice
    from swarm_marl.core.metrics import bond_strains
    from swarm_marl.envs.rendering import SwarmRenderer

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every={every!r} is invalid: expected an integer >= 1")
    options = policy_env_options(policy, env_options)
    config = AESFlockConfig.from_kwargs(**options)
    steps = tuple(range(0, config.max_cycles + 1, every))
    result = run_episode(policy, options, int(seed), snapshot_steps=steps)
    lattice = build_lattice(config.physics)
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    renderer = SwarmRenderer("rgb_array", fps=30)
    frames = []
    try:
        for step in sorted(result.snapshots):
            positions, headings, alive = result.snapshots[step]
            bonds, strains = lattice.bonds, bond_strains(np.asarray(positions)[None], lattice)[0]
            failed = ~np.asarray(alive)
            if failed.any() and config.failure_mode == "vanish":  # a vanished robot's bonds are cut
                kept = ~(failed[bonds[:, 0]] | failed[bonds[:, 1]])
                bonds, strains = bonds[kept], strains[kept]
            frame = renderer.draw(np.asarray(positions), np.asarray(headings), bonds, strains, failed)
            assert frame is not None  # "rgb_array" mode returns the frame
            image = Image.fromarray(frame)
            text = f"t = {step}   polarisation = {result.trace['polarisation'][step]:.3f}"
            ImageDraw.Draw(image).text((10, 10), text, fill=(0, 0, 0))
            frames.append(np.asarray(image))
    finally:
        renderer.close()
    return frames, result


def write_video(frames: list[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write ``frames`` as a GIF (Pillow) or MP4 (imageio-ffmpeg), chosen by the suffix; atomic."""
    path = Path(path)
    if path.suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"output {path} has an unknown suffix: expected one of {VIDEO_SUFFIXES}")
    if not frames:
        raise ValueError("no frames to write")
    if path.suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(frame) for frame in frames]
        with atomic_writer(path, "wb") as handle:
            images[0].save(
                handle, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
            )
        return path
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401 - the plugin imageio needs for MP4
    except ImportError as error:
        raise ImportError(
            "writing MP4 needs imageio and its ffmpeg plugin: pip install imageio imageio-ffmpeg (or write a .gif)"
        ) from error
    # ffmpeg picks the container from the name, so the temporary file keeps the suffix.
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp{path.suffix}"
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with imageio.get_writer(str(tmp), fps=fps, codec="libx264", macro_block_size=8, format="FFMPEG") as writer:
            for frame in frames:
                writer.append_data(frame)  # type: ignore[attr-defined]  # the FFMPEG writer has it
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
