"""The saved-policy convention shared by every algorithm, bundled or third-party.

A saved policy is a directory::

    my_policy/
        policy.json      # written by save_policy_metadata: which algorithm, setting, env options ...
        <weights>        # whatever the algorithm's own loader needs (JSON, torch tensors, an SB3 zip)

``policy.json`` holds exactly these keys::

    {
      "format_version": 1,
      "algorithm": "static_search",          # entry-point name, or "package.module:Name"
      "setting": "centralised",              # or "decentralised"
      "env_options": {...},                  # the AESFlockConfig fields it was trained with
      "hyperparameters": {...},              # keyword arguments that rebuild the algorithm
      "swarm_marl_version": "0.1.0"
    }

so that :func:`swarm_marl.algorithms.load_policy` can rebuild the algorithm with
``get_algorithm(algorithm, **hyperparameters)`` in a fresh process and hand it the directory. The
file is plain JSON so that it can be read, diffed and checked without importing any algorithm.

Trust: loading a policy directory *runs code*. ``load_policy`` imports the module that
``"algorithm"`` names, and that algorithm's loader may unpickle. Stable-Baselines3 ``.zip`` files
are pickles: ``PPO.load`` and friends ``cloudpickle.loads`` the stored objects (schedules, spaces,
...), which can execute arbitrary code, so SB3 zips must come only from trusted sources. Tensors that
swarm_marl writes itself go through :func:`save_torch_state` / :func:`load_torch_state`, which load
with ``torch.load(..., weights_only=True)`` and refuse anything but tensors and plain containers.

Nothing here imports torch at import time: :func:`load_torch_state` imports it when called.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gymnasium import spaces

from swarm_marl._atomic import atomic_write_text
from swarm_marl.algorithms.registry import (
    UntrustedCodeError,
    algorithm_spec,
    check_env_overrides,
    get_algorithm,
    is_trusted_spec,
    resolve_algorithm_class,
)
from swarm_marl.api import SETTINGS, Policy, Setting
from swarm_marl.envs.aes_flock import AESFlockEnv
from swarm_marl.envs.centralised import AESFlockCentralisedEnv

#: Version of the ``policy.json`` layout; readers refuse files from a newer layout.
FORMAT_VERSION = 1
#: Name of the metadata file inside a saved policy's directory.
METADATA_FILE = "policy.json"
#: File of the bundled learners' saved tensors, beside ``policy.json`` (see :func:`save_torch_state`).
WEIGHTS_FILE = "weights.pt"
_METADATA_KEYS = ("format_version", "algorithm", "setting", "env_options", "hyperparameters", "swarm_marl_version")


@dataclass(frozen=True)
class PolicyMetadata:
    """The contents of a saved policy's ``policy.json``."""

    format_version: int
    """Layout version of the file (``FORMAT_VERSION`` when written by this swarm_marl)."""
    algorithm: str
    """Spec that :func:`swarm_marl.algorithms.get_algorithm` resolves: entry-point name or "module:Name"."""
    setting: Setting
    """"centralised" or "decentralised": which env the policy acts in."""
    env_options: dict[str, Any]
    """The :class:`swarm_marl.config.AESFlockConfig` keyword options the policy was trained with."""
    hyperparameters: dict[str, Any]
    """Keyword arguments that rebuild the algorithm (including ``setting`` where it takes one)."""
    swarm_marl_version: str
    """The swarm_marl version that wrote the file."""


def save_policy_metadata(
    path: str | Path,
    *,
    algorithm: str | type | object,
    setting: Setting,
    env_options: Mapping[str, Any],
    hyperparameters: Mapping[str, Any],
) -> Path:
    """Create the policy directory ``path`` if needed and write its ``policy.json``; return the file.

    ``algorithm`` is a spec string, or an algorithm class or instance whose spec is derived with
    :func:`swarm_marl.algorithms.registry.algorithm_spec` (its entry-point name when it has one), so
    that a policy saved by a third-party algorithm names code a fresh process can import. Values must
    be JSON-serialisable (tuples become lists). The file is written atomically (temp file + rename) so
    that a crash never leaves a half-written ``policy.json`` beside valid weights.
    """
    from swarm_marl import __version__

    if setting not in SETTINGS:
        raise ValueError(f"setting={setting!r} is invalid: expected one of {SETTINGS}")
    spec = algorithm if isinstance(algorithm, str) else algorithm_spec(algorithm)
    metadata = PolicyMetadata(
        format_version=FORMAT_VERSION,
        algorithm=spec,
        setting=setting,
        env_options=dict(env_options),
        hyperparameters=dict(hyperparameters),
        swarm_marl_version=__version__,
    )
    directory = Path(path)
    directory.mkdir(parents=True, exist_ok=True)
    try:
        text = json.dumps(dataclasses.asdict(metadata), indent=2, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise ValueError(f"policy metadata for {spec!r} is not plain JSON (numbers, strings, lists, dicts): {error}") from error
    return write_text_atomically(directory / METADATA_FILE, text + "\n")



def save_policy_metadata_of(policy: Any, path: str | Path) -> Path:
    """:func:`save_policy_metadata` for a policy object that carries ``algorithm``, ``setting``,
    ``env_options`` and ``hyperparameters`` attributes (every bundled policy does)."""
    return save_policy_metadata(
        path,
        algorithm=policy.algorithm,
        setting=policy.setting,
        env_options=policy.env_options,
        hyperparameters=policy.hyperparameters,
    )

def read_policy_metadata(path: str | Path) -> PolicyMetadata:
    """Read and check ``policy.json`` of the policy directory ``path``.

    Raises ``FileNotFoundError`` when the directory has no ``policy.json`` (not a saved policy) and
    ``ValueError`` for a malformed file or one written in a newer layout.
    """
    file = Path(path) / METADATA_FILE
    if not file.is_file():
        raise FileNotFoundError(f"{file} does not exist: {path} is not a saved policy directory")
    try:
        data = json.loads(file.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{file} is not valid JSON: {error}") from error
    if not isinstance(data, dict):
        raise ValueError(f"{file} must hold a JSON object, got {type(data).__name__}")
    missing = [key for key in _METADATA_KEYS if key not in data]
    if missing:
        raise ValueError(f"{file} lacks the key(s) {missing}; expected {list(_METADATA_KEYS)}")
    version = data["format_version"]
    if not isinstance(version, int) or version < 1:
        raise ValueError(f"{file}: format_version={version!r} is invalid: expected an integer >= 1")
    if version > FORMAT_VERSION:
        raise ValueError(
            f"{file}: format_version={version} was written by a newer swarm_marl "
            f"({data['swarm_marl_version']}); this one reads versions <= {FORMAT_VERSION}"
        )
    if data["setting"] not in SETTINGS:
        raise ValueError(f"{file}: setting={data['setting']!r} is invalid: expected one of {SETTINGS}")
    for key in ("env_options", "hyperparameters"):
        if not isinstance(data[key], dict):
            raise ValueError(f"{file}: {key} must be a JSON object, got {type(data[key]).__name__}")
    if not isinstance(data["algorithm"], str) or not data["algorithm"]:
        raise ValueError(f"{file}: algorithm={data['algorithm']!r} is invalid: expected a non-empty spec string")
    return PolicyMetadata(**{key: data[key] for key in _METADATA_KEYS})


def own_policy_metadata(path: str | Path, algorithm: Any) -> PolicyMetadata:
    """The metadata of the policy under ``path``, which ``algorithm``'s own class must have saved in
    ``algorithm``'s setting; ``ValueError`` naming the path otherwise (every learner's loader checks this)."""
    metadata = read_policy_metadata(path)
    saved_by, this_class = resolve_algorithm_class(metadata.algorithm), type(algorithm)
    if saved_by is not this_class:
        raise ValueError(f"policy at {path} was saved by {metadata.algorithm!r}, not by {this_class.__name__}")
    if metadata.setting != algorithm.setting:
        raise ValueError(f"policy at {path} is {metadata.setting}, but {algorithm.name} is {algorithm.setting}")
    return metadata


def spaces_of(setting: Setting, env_options: Mapping[str, Any]) -> tuple[spaces.Box, spaces.Box]:
    """(observation space, action space) of one agent of the setting's env with these (saved) options."""
    options = env_kwargs(env_options)
    if setting == "centralised":
        centralised = AESFlockCentralisedEnv(**options)
        observation_space, action_space = centralised.observation_space, centralised.action_space
    else:
        env = AESFlockEnv(**options)
        agent = env.possible_agents[0]
        observation_space, action_space = env.observation_space(agent), env.action_space(agent)
    assert isinstance(observation_space, spaces.Box) and isinstance(action_space, spaces.Box)
    return observation_space, action_space


def env_kwargs(env_options: Mapping[str, Any]) -> dict[str, Any]:
    """Env options read from JSON (a ``policy.json``, a suite) as the env constructors take them:
    lists back to tuples."""
    return {name: tuple(value) if isinstance(value, list) else value for name, value in env_options.items()}


def load_policy(path: str | Path, *, trust_code: bool = False) -> Policy:
    """Load a saved policy directory in any process: read ``policy.json``, rebuild, dispatch.

    The algorithm named in the file is rebuilt with ``get_algorithm(algorithm, **hyperparameters)``
    and its ``load_policy(path)`` does the rest. That imports the named module, so a name that is
    neither a registered entry point nor bundled with swarm_marl (:func:`~swarm_marl.algorithms.registry.is_trusted_spec`) raises
    :class:`UntrustedCodeError` before anything is imported, unless ``trust_code=True``: pass it
    only for policy directories from a source you trust (see this module's docstring on pickles). The loaded policy's ``env_overrides`` must be ones its algorithm declares
    (:func:`~swarm_marl.algorithms.registry.check_env_overrides`).
    """
    metadata = read_policy_metadata(path)
    if not trust_code and not is_trusted_spec(metadata.algorithm):
        raise UntrustedCodeError(
            f"{Path(path) / METADATA_FILE} names the algorithm {metadata.algorithm!r}, which is neither a registered "
            "entry point nor bundled with swarm_marl; loading it would run that code: pass trust_code=True "
            "(--trust-code) if you trust where this policy came from"
        )
    algorithm = get_algorithm(metadata.algorithm, **metadata.hyperparameters)
    policy = algorithm.load_policy(path)
    if not isinstance(policy, Policy):
        raise TypeError(f"{metadata.algorithm}.load_policy returned a {type(policy).__name__}, which is not a Policy")
    if policy.setting != metadata.setting:
        raise ValueError(f"policy at {path} declares setting {metadata.setting!r} but loaded as {policy.setting!r}")
    check_env_overrides(algorithm, policy, path)
    return policy


def env_options_of(env: Any) -> dict[str, Any]:
    """The :class:`~swarm_marl.config.AESFlockConfig` options of a (possibly wrapped) swarm_marl env.

    What a policy records as ``env_options``: every field, so that the file stays meaningful if a
    default changes later. Works through Gymnasium and PettingZoo wrappers (``env.unwrapped``).
    """
    base = getattr(env, "unwrapped", env)
    config = getattr(base, "config", None)
    if config is None or not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise TypeError(f"{type(env).__name__} is not a swarm_marl env (it has no AESFlockConfig .config)")
    return dataclasses.asdict(config)


def policy_env_options(policy: Any, env_options: Mapping[str, Any]) -> dict[str, Any]:
    """The env options to evaluate ``policy`` with: ``env_options`` updated by ``policy.env_overrides``.

    Policies that run at *model level* (for example the lab's hand-tuned gains, whose alpha lies
    outside both presets' bounds) declare the env options they need in an optional
    ``env_overrides`` mapping; policies without the attribute need none. Evaluation code builds
    every env for a policy through this function so that such policies see the env they act in.
    """
    return {**env_options, **dict(getattr(policy, "env_overrides", None) or {})}


def write_text_atomically(file: str | Path, text: str) -> Path:
    """Write ``text`` to ``file`` crash-safely (see :mod:`swarm_marl._atomic`); returns the path."""
    atomic_write_text(file, text)
    return Path(file)


def save_torch_state(file: str | Path, state: Mapping[str, Any]) -> Path:
    """Save tensors (a state dict, or a dict of state dicts and numbers) with ``torch.save``.

    Keep the contents to tensors, numbers, strings and containers of them, so that
    :func:`load_torch_state` can read the file back with ``weights_only=True``.
    """
    import torch

    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    torch.save(dict(state), file)
    return file


def load_torch_state(file: str | Path, map_location: str = "cpu") -> dict[str, Any]:
    """Load a file written by :func:`save_torch_state` with ``torch.load(..., weights_only=True)``.

    ``weights_only=True`` makes torch's unpickler accept only tensors and plain containers, so a
    tampered file raises ``pickle.UnpicklingError`` instead of running code. (SB3 ``.zip`` files are
    not loaded through here: they are pickles and must come from trusted sources.)
    """
    import pickle

    import torch

    file = Path(file)
    if not file.is_file():
        raise FileNotFoundError(f"{file} does not exist")
    try:
        state = torch.load(file, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as error:
        # torch's message is a page of advice; the reason is the sentence after "WeightsUnpickler error:".
        text = str(error)
        detail = text.partition("WeightsUnpickler error:")[2].strip().split("\n\n")[0] or text.strip()
        detail = " ".join(detail.split()).split(". ")[0].rstrip(".")
        if "Unsupported global" in detail:
            raise pickle.UnpicklingError(
                f"{file} holds objects that weights_only loading refuses (unpickling them could run code): {detail}"
            ) from None
        raise ValueError(f"{file} is not a whole tensor file written by save_torch_state ({detail})") from None
    except Exception as error:  # noqa: BLE001 - torch reports a cut-short or foreign file as OSError, KeyError, EOFError, ...
        first = str(error).strip().splitlines()[0] if str(error).strip() else "unexpected end of file"
        raise ValueError(
            f"{file} is not a whole tensor file written by save_torch_state ({type(error).__name__}: {first})"
        ) from None
    if not isinstance(state, dict):
        raise ValueError(f"{file} holds a {type(state).__name__}, expected a dict written by save_torch_state")
    return state
