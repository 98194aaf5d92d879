"""The names a task is published under, all derived from the task's own name in one place.

A task's name is what ``AESFlockConfig(task=...)`` takes: ``"vN"`` for a version of the AES flocking
task (``"v0"``, ``"v1"``), or ``"<family>_vN"`` (snake case, e.g. ``"example_v0"``) for a task of
another family, such as a third party's. From it, :meth:`TaskIds.of` derives:

| field      | "v1"                            | "example_v0"                  |
|------------|---------------------------------|-------------------------------|
| module     | `aes_flock_v1`                  | `example_v0`                  |
| gymnasium  | `swarm_marl/AESFlock-v1`        | `swarm_marl/Example-v0`       |
| pettingzoo | `swarm_marl/AESFlockRobots-v1`  | `swarm_marl/ExampleRobots-v0` |
| benchmarl  | `AES_FLOCK_V1`                  | `EXAMPLE_V0`                  |
| marl_eval  | `aes_flock_v1`                  | `example_v0`                  |
| caption    | `swarm_marl aes_flock_v1`       | `swarm_marl example_v0`       |
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: A task name: ``vN`` or ``<family>_vN`` with a snake-case family.
NAME_PATTERN = re.compile(r"(?:(?P<family>[a-z][a-z0-9]*(?:_[a-z0-9]+)*)_)?v(?P<version>0|[1-9][0-9]*)")
#: The family of the names ``vN``: the AES flocking task, in snake case and as Gymnasium spells it.
AES_FLOCK = ("aes_flock", "AESFlock")
#: The Gymnasium and PettingZoo namespace of every published id.
NAMESPACE = "swarm_marl"


@dataclass(frozen=True)
class TaskIds:
    """Where one task is published (see the module docstring for what each name is derived from)."""

    module: str
    """``swarm_marl.<module>``: PettingZoo-style factories of the per-robot env; also the envs'
    ``metadata["name"]``."""
    gymnasium: str
    """Gymnasium id of the centralised env; its vector entry point is the batched vector env."""
    pettingzoo: str
    """PettingZoo id of the per-robot env (parallel and AEC registries)."""
    benchmarl: str
    """Member of :class:`swarm_marl.integrations.benchmarl.AESFlockTask`."""
    marl_eval: str
    """Environment name in ``marl_eval.json``."""
    caption: str
    """Title of the rendering window."""

    @classmethod
    def of(cls, name: str) -> TaskIds:
        """The ids of the task ``name``; ``ValueError`` when ``name`` is not ``vN`` or ``<family>_vN``."""
        match = NAME_PATTERN.fullmatch(name) if isinstance(name, str) else None
        if match is None:
            raise ValueError(f"task name {name!r} is invalid: expected 'vN' or '<family>_vN' (snake case, e.g. "
                             f"'example_v0')")
        family = match["family"]
        snake, camel = (family, "".join(part.capitalize() for part in family.split("_"))) if family else AES_FLOCK
        version = match["version"]
        module = f"{snake}_v{version}"
        return cls(
            module=module,
            gymnasium=f"{NAMESPACE}/{camel}-v{version}",
            pettingzoo=f"{NAMESPACE}/{camel}Robots-v{version}",
            benchmarl=module.upper(),
            marl_eval=module,
            caption=f"{NAMESPACE} {module}",
        )
