"""The per-robot AES flocking task as a BenchMARL task (extra ``swarm_marl[benchmarl]``).

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from swarm_marl.integrations.benchmarl import AESFlockTask

    task = AESFlockTask.AES_FLOCK_V1.get_task(config={"n_robots": 25, "max_cycles": 200})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=ExperimentConfig.get_from_yaml()).run()

One member of :class:`AESFlockTask` per registered task (:data:`swarm_marl.tasks.TASKS`), named
``task.ids.benchmarl`` (``AES_FLOCK_V1`` builds ``aes_flock_v1``, ``AES_FLOCK_V0`` the paper's
``aes_flock_v0``), made when this module is imported: a task registered by a ``register_task`` call
after that has no member (tasks of the ``swarm_marl.tasks`` entry points always have one).
``config`` holds the env's options (fields of :class:`swarm_marl.config.AESFlockConfig`; unknown
names fail when the env is built), with one default changed: ``state_format`` is "flat" here, so
that the global state that MAPPO's and MADDPG's centralised critics read fits BenchMARL's MLP
(pass ``state_format="hwc"`` for its CNN, which reads (H, W, C)); and ``failed_agents`` is "mask",
because BenchMARL (through TorchRL's ``PettingZooWrapper``) keeps a fixed group: under "remove" a
failed robot's termination ends the whole episode at the first failure, so a task whose robots can
fail (``config.n_failing`` > 0) refuses ``failed_agents="remove"``, naming "mask". Actions are continuous only
(the task's gains); the robots form one group, ``"robot"``, so ``share_policy_params`` gives one
policy for all of them. BenchMARL's ``num_envs`` copies are one env each, stepped by its
``SerialEnv``; the env has no render hook here (``has_render`` is False; an override that turns it
on meets :func:`check_torchvision` at the first frame). BenchMARL logs every
info key of the env (``collection/robot/info/polarisation``, ...) by itself.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable
from types import ModuleType
from typing import Any

from benchmarl.environments.common import Task
from benchmarl.environments.pettingzoo.common import PettingZooClass
from benchmarl.utils import DEVICE_TYPING
from torchrl.envs import EnvBase, PettingZooWrapper

from swarm_marl.tasks import TASKS

#: Option defaults of the BenchMARL task that differ from the env's own.
TASK_DEFAULTS: dict[str, Any] = {"state_format": "flat", "failed_agents": "mask"}


def check_torchvision() -> None:
    """Raise ImportError, saying why, where torchvision cannot be imported beside this torch.

    BenchMARL's loggers write evaluation videos with torchvision. PyPI serves torchvision for Linux
    only as CUDA builds (0.28.0+cu130 for torch 2.13.0), whose compiled ops need torch's CUDA
    libraries: beside the CPU torch, ``import torchvision`` fails with ``operator torchvision::nms does
    not exist``. A CPU build (0.28.0+cpu) comes only from PyTorch's own wheel index.
    """
    try:
        importlib.import_module("torchvision")
    except Exception as error:  # RuntimeError for a CUDA build beside a CPU torch, ImportError if absent
        import torch

        try:
            installed = f"torchvision {importlib.metadata.version('torchvision')}"
        except importlib.metadata.PackageNotFoundError:
            installed = "no torchvision"
        raise ImportError(
            f"BenchMARL writes its videos with torchvision, and {installed} does not import beside torch "
            f"{torch.__version__} ({type(error).__name__}: {error}); install the torchvision build made for "
            "this torch (for the CPU torch 2.13.0: torchvision==0.28.0+cpu from PyTorch's CPU wheel index, "
            "which PyPI does not serve), or leave ExperimentConfig.render False (docs/integrations.md)"
        ) from error


class AESFlockTaskClass(PettingZooClass):
    """The specs come from BenchMARL's PettingZoo task (one group, infos under ``info``, ``state``)."""

    def env_options(self) -> dict[str, Any]:
        return {**TASK_DEFAULTS, **self.config}

    def _module(self) -> ModuleType:
        task = next((task for task in TASKS.values() if task.ids.benchmarl == self.name), None)
        if task is None:
            raise ValueError(f"{self.name!r} names no registered task: expected one of "
                             f"{tuple(task.ids.benchmarl for task in TASKS.values())}")
        return importlib.import_module(f"swarm_marl.{task.ids.module}")

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: DEVICE_TYPING) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("the AES flocking task has continuous actions only (the gains): use "
                             "ExperimentConfig.prefer_continuous_actions=True")
        module, options = self._module(), self.env_options()
        env = module.parallel_env(**options)  # fail here, not in a collector worker, on a bad option
        if env.failed_agents == "remove" and env.config.n_failing > 0:
            raise ValueError(
                'failed_agents="remove" cannot serve BenchMARL: its group of robots is fixed, so the first '
                "robot failure would end every episode (TorchRL's PettingZooWrapper reads the failed robot's "
                'termination as the episode\'s end); use failed_agents="mask" (the task\'s default), which keeps '
                'failed robots in the group with info["active"] False')
        return lambda: PettingZooWrapper(module.parallel_env(**options), return_state=True, use_mask=False,
                                         categorical_actions=True, seed=seed, device=device)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    @staticmethod
    def render_callback(experiment: Any, env: EnvBase, data: Any) -> Any:
        # BenchMARL calls this once per evaluation step when it records a video (has_render True, a
        # user's override here), and then writes the video with torchvision: fail on the first frame,
        # with the reason, rather than deep inside the logger at the end of the evaluation.
        check_torchvision()
        return PettingZooClass.render_callback(experiment, env, data)

    def max_steps(self, env: EnvBase) -> int:
        return self._module().parallel_env(**self.env_options()).config.max_cycles

    @staticmethod
    def env_name() -> str:
        return "swarm_marl"


class _AESFlockTaskMembers(Task):
    """What every member of :data:`AESFlockTask` does (an Enum with members cannot be subclassed,
    so the members are made by Enum's functional API over this member-less base)."""

    @staticmethod
    def associated_class():
        return AESFlockTaskClass

    def get_task(self, config: dict[str, Any] | None = None) -> AESFlockTaskClass:
        # BenchMARL would read a YAML from its own package for config=None; the defaults live in the env.
        return self.associated_class()(name=self.name, config=dict(config or {}))


#: The registered tasks as BenchMARL tasks; ``get_task(config)`` with the env's options (None: defaults).
AESFlockTask = _AESFlockTaskMembers(
    "AESFlockTask", [(task.ids.benchmarl, None) for task in TASKS.values()], module=__name__,
    qualname="AESFlockTask",
)


__all__ = ["TASK_DEFAULTS", "AESFlockTask", "AESFlockTaskClass", "check_torchvision"]
