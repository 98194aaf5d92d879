"""Finding algorithms by name, so that the benchmark has no special case for any of them.

An algorithm spec is one of

* an entry-point name in the ``swarm_marl.algorithms`` group, e.g. ``"static_search"``. Bundled
  algorithms register there in swarm_marl's ``pyproject.toml``; a third-party package adds its own::

      [project.entry-points."swarm_marl.algorithms"]
      my_algo = "my_package.my_module:MyAlgorithm"

* ``"package.module:Name"``: any importable module (``Name`` may be dotted, ``Outer.Inner``); a
  bundled module's former path that committed results name still resolves (:data:`MOVED_MODULES`);
* ``"path/to/file.py:Name"``: a Python file, imported under a private module name.

The named object must be a class whose instances satisfy :class:`~swarm_marl.api.Algorithm`;
it is checked before it is instantiated (it must define ``train`` and ``load_policy``) and after
(``name`` a non-empty string, ``setting`` one of ``SETTINGS``).

Trust: resolving a spec imports code (its module's top-level code runs). A spec that the user names
directly (a Python call, a command-line argument) is trusted for that command. A spec found only
inside a file (a saved policy's ``policy.json``, read by
:func:`~swarm_marl.algorithms.policy_io.load_policy`; a suite file, read by
:func:`swarm_marl.benchmark.suites.load_suite`) is trusted only when it names a registered entry point or
an algorithm bundled with swarm_marl (:func:`is_trusted_spec`); any other module or file is refused with
:class:`UntrustedCodeError` unless the caller passes ``trust_code=True`` (the convention of
``trust_remote_code`` in the Hugging Face libraries).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Mapping
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from types import MappingProxyType
from typing import Any

from swarm_marl.api import SETTINGS, Algorithm

#: The entry-point group that algorithms register in.
ENTRY_POINT_GROUP = "swarm_marl.algorithms"
#: Prefix of the private module names that "file.py:Name" specs are imported under.
_FILE_MODULE_PREFIX = "_swarm_marl_plugin_"
#: Former paths of bundled modules that committed results still name in "module:Name" specs. A
#: run's spec is part of its ``run.json`` and of the fingerprint that decides whether a finished run
#: is reused (and the built-in v1 suites name these specs, so that their committed runs stay
#: finished), so such a spec must keep resolving to the same class after the module moved.
MOVED_MODULES: Mapping[str, str] = MappingProxyType({
    "swarm_marl.algorithms.ddpg_batched": "swarm_marl.algorithms.ddpg.batched",
    "swarm_marl.algorithms.td3_shared_batched": "swarm_marl.algorithms.td3.batched",
})


class UnknownAlgorithmError(LookupError):
    """A spec that names no registered algorithm and is not a "module:Name" string."""


class UntrustedCodeError(RuntimeError):
    """A saved policy or a suite file names code that is neither registered nor bundled, and the
    caller did not pass ``trust_code=True``."""


def _entry_points() -> dict[str, list[EntryPoint]]:
    """Entry points of the group by name (a list, since two distributions may claim one name)."""
    found: dict[str, list[EntryPoint]] = {}
    for point in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(point.name, []).append(point)
    return found


def list_algorithms() -> list[str]:
    """Sorted entry-point names of the registered algorithms (nothing is imported)."""
    return sorted(_entry_points())


def _import_file(file: Path) -> Any:
    """Import a Python file as a module named after its resolved path, once per path."""
    file = file.expanduser().resolve()
    if not file.is_file():
        raise UnknownAlgorithmError(f"algorithm file {str(file)!r} does not exist")
    digest = hashlib.sha1(str(file).encode()).hexdigest()[:12]
    module_name = f"{_FILE_MODULE_PREFIX}{file.stem}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, file)
    if spec is None or spec.loader is None:
        raise UnknownAlgorithmError(f"cannot import {str(file)!r} as a Python module")
    module = importlib.util.module_from_spec(spec)
    # Registered before running it: dataclasses and typing look the module up while the class is built.
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def _resolve_reference(spec: str) -> Any:
    """The object named by "module:Name" or "file.py:Name"."""
    module_part, _, attribute = spec.rpartition(":")
    if not module_part or not attribute:
        raise UnknownAlgorithmError(f"algorithm spec {spec!r} is malformed: expected 'package.module:Name'")
    if module_part.endswith(".py") or "/" in module_part or "\\" in module_part:
        module = _import_file(Path(module_part))
    else:
        try:
            module = importlib.import_module(MOVED_MODULES.get(module_part, module_part))
        except ModuleNotFoundError as error:
            if error.name is not None and module_part.startswith(error.name):
                raise UnknownAlgorithmError(
                    f"algorithm spec {spec!r}: module {module_part!r} cannot be imported ({error}); "
                    f"is its directory on sys.path?"
                ) from error
            raise  # the module exists but one of its own imports is missing: show that as it is
    target: Any = module
    for part in attribute.split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise UnknownAlgorithmError(f"algorithm spec {spec!r}: {module_part!r} has no attribute {attribute!r}") from None
    return target


def resolve_algorithm_class(spec: str) -> type:
    """The algorithm class named by ``spec`` (see the module docstring), imported but not instantiated."""
    if not isinstance(spec, str) or not spec:
        raise UnknownAlgorithmError(f"algorithm spec {spec!r} is invalid: expected a non-empty string")
    if ":" in spec:
        target = _resolve_reference(spec)
    else:
        points = _entry_points()
        if spec not in points:
            known = sorted(points)
            raise UnknownAlgorithmError(
                f"unknown algorithm {spec!r}; registered algorithms (entry-point group {ENTRY_POINT_GROUP!r}): "
                f"{known}; or pass a 'package.module:Name' spec"
            )
        claims = points[spec]
        if len({point.value for point in claims}) > 1:
            owners = [f"{point.value} (from {point.dist.name if point.dist else '?'})" for point in claims]
            raise UnknownAlgorithmError(f"algorithm name {spec!r} is registered more than once: {owners}; use a 'module:Name' spec")
        try:
            target = claims[0].load()
        except (ImportError, AttributeError) as error:
            raise UnknownAlgorithmError(
                f"algorithm {spec!r} is registered as {claims[0].value!r} but cannot be loaded: {error}"
            ) from error
    if not inspect.isclass(target):
        raise TypeError(f"algorithm spec {spec!r} names a {type(target).__name__}, expected an algorithm class")
    missing = [member for member in ("train", "load_policy") if not callable(getattr(target, member, None))]
    if missing:
        raise TypeError(f"{target.__module__}:{target.__qualname__} is not an algorithm: it has no {missing} method(s)")
    return target


def get_algorithm(spec: str, /, **hyperparameters: Any) -> Algorithm:
    """Find the algorithm ``spec`` (entry-point name, "module:Name" or "file.py:Name") and build it.

    ``hyperparameters`` are passed to the class's constructor. Raises ``UnknownAlgorithmError``
    (listing the registered names) for an unknown spec, ``TypeError`` for hyperparameters the class
    does not accept (listing those it does) or for an object that does not satisfy the protocol.
    """
    cls = resolve_algorithm_class(spec)
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):
        signature = None
    if signature is not None:
        accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values())
        accepted = [name for name, p in signature.parameters.items() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        unknown = sorted(set(hyperparameters) - set(accepted))
        if unknown and not accepts_any:
            raise TypeError(f"algorithm {spec!r} got unknown hyperparameter(s) {unknown}; it accepts {accepted}")
    algorithm = cls(**hyperparameters)
    if not isinstance(algorithm, Algorithm):
        missing = [m for m in ("name", "setting", "train", "load_policy") if not hasattr(algorithm, m)]
        raise TypeError(f"algorithm {spec!r} ({cls.__qualname__}) does not satisfy the Algorithm protocol: missing {missing}")
    if not isinstance(algorithm.name, str) or not algorithm.name:
        raise TypeError(f"algorithm {spec!r}: name={algorithm.name!r} is invalid: expected a non-empty string")
    if algorithm.setting not in SETTINGS:
        raise TypeError(f"algorithm {spec!r}: setting={algorithm.setting!r} is invalid: expected one of {SETTINGS}")
    return algorithm


def algorithm_spec(algorithm: type | object) -> str:
    """The spec that resolves back to ``algorithm`` (a class or an instance) in a fresh process.

    Its entry-point name when exactly that class is registered, else "module:QualifiedName". A class
    defined in a script run as ``python script.py`` (module ``__main__``) gets the script's absolute
    path ("/abs/script.py:Name"), and ``python -m package.module`` gets the module's name, because
    ``__main__`` would name a different program in the process that loads the policy. A class that
    was itself loaded from a "file.py:Name" spec gets that file's path back.
    """
    cls = algorithm if inspect.isclass(algorithm) else type(algorithm)
    module, qualname = cls.__module__, cls.__qualname__
    target = f"{module}:{qualname}"
    for name, points in _entry_points().items():
        if any(point.value.replace(" ", "") == target for point in points) and len(points) == 1:
            return name
    if module.startswith(_FILE_MODULE_PREFIX) and getattr(sys.modules.get(module), "__file__", None):
        return f"{sys.modules[module].__file__}:{qualname}"
    if module == "__main__":
        main = sys.modules["__main__"]
        main_spec = getattr(main, "__spec__", None)
        if main_spec is not None and main_spec.name not in ("__main__", ""):
            return f"{main_spec.name}:{qualname}"
        file = getattr(main, "__file__", None)
        if file is None:
            raise ValueError(
                f"{qualname} is defined in an interactive __main__ with no file: a policy saved by it could "
                f"not be reloaded; define the algorithm in a module or pass algorithm='module:Name'"
            )
        return f"{Path(file).resolve()}:{qualname}"
    return target


def is_trusted_spec(spec: str) -> bool:
    """Whether a spec read from a file may be imported without the user's say-so: an entry-point
    name (an installed distribution registered it), a "module:Name" of swarm_marl's own package, or
    exactly the target of a registered entry point. Files and other modules are not. Imports nothing."""
    if ":" not in spec:
        return True
    module_part = spec.rpartition(":")[0]
    if all(part.isidentifier() for part in module_part.split(".")) and module_part.split(".")[0] == "swarm_marl":
        return True
    target = spec.replace(" ", "")
    return any(point.value.replace(" ", "") == target for points in _entry_points().values() for point in points)


def check_env_overrides(algorithm: Any, policy: Any, where: str | Path) -> None:
    """Refuse a policy whose ``env_overrides`` hold an option that its algorithm does not declare
    in ``allowed_env_overrides`` (none by default): the evaluation env is the scenario's."""
    carried = getattr(policy, "env_overrides", None) or {}
    if not isinstance(carried, Mapping):
        raise TypeError(f"policy at {where}: env_overrides={carried!r} is invalid: expected a mapping of env options")
    allowed = sorted(getattr(algorithm, "allowed_env_overrides", ()) or ())
    refused = sorted(set(carried) - set(allowed))
    if refused:
        raise ValueError(
            f"policy at {where} carries env_overrides {refused}, which its algorithm {algorithm.name!r} does not "
            f"declare (allowed_env_overrides: {allowed}): the evaluation env is the scenario's"
        )
