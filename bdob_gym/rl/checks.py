"""Checks of a run's arguments that fail in one line before anything starts (no calibration, no
environment processes): the ``rl`` extra, the algorithm's and the environment's keyword arguments.

``name`` is how the caller knows the argument: ``algo_kwargs`` in Python, ``--algo-kwargs`` on the
command line."""

from __future__ import annotations

import difflib
import inspect

import gymnasium as gym

# arguments that `bdob_gym.rl.train.train` sets itself, and where a user sets them instead
SET_BY_TRAIN = {
    "policy": "it is MlpPolicy",
    "env": "it is the run's vectorised environment",
    "seed": "use seed (--seed)",
    "device": "the networks run on the CPU",
    "verbose": "use verbose (--verbose)",
}


def require_rl_extra(command: str, tensorboard: bool = False) -> None:
    """Refuse in one line naming the ``rl`` extra when stable-baselines3 or torch (or, for training,
    tensorboard) is missing."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401

        if tensorboard:
            import tensorboard as _tensorboard  # noqa: F401
    except ImportError as exc:
        missing = exc.name or "a dependency"
        raise ValueError(
            f"{command} needs the 'rl' extra ({missing} is not installed): pip install \"bdob-gym[rl]\" "
            "(install torch first, as the README says, to avoid a CUDA build of several GB)"
        ) from None


def _unknown(key: str, known: set[str], name: str, owner: str) -> ValueError:
    close = difflib.get_close_matches(key, sorted(known), n=3)
    hint = f"did you mean {', '.join(close)}?" if close else f"it takes: {', '.join(sorted(known))}"
    return ValueError(f"{name}: {owner} takes no argument {key!r}; {hint}")


def check_algo_kwargs(algo: str, kwargs: dict, name: str = "algo_kwargs") -> None:
    """Every key of ``kwargs`` is a keyword argument of ``algo``'s stable-baselines3 class and not one
    that training sets itself."""
    from bdob_gym.rl.train import algorithm_class

    if not isinstance(kwargs, dict):
        raise ValueError(f"{name} must be a JSON object (a dict), got {type(kwargs).__name__}")
    cls = algorithm_class(algo)
    parameters = inspect.signature(cls.__init__).parameters
    known = {k for k, p in parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    known -= {"self", *SET_BY_TRAIN}
    for key in kwargs:
        if key in SET_BY_TRAIN:
            raise ValueError(f"{name}: {key!r} is set by bdob-gym ({SET_BY_TRAIN[key]})")
        if key not in known:
            raise _unknown(key, known, name, cls.__name__)


def env_arguments(env_id: str) -> set[str] | None:
    """The keyword arguments ``gym.make(env_id, ...)`` accepts, or None where its constructor takes any."""
    spec = gym.spec(env_id)
    creator = spec.entry_point
    if isinstance(creator, str):
        creator = gym.envs.registration.load_env_creator(creator)
    parameters = inspect.signature(creator).parameters
    if any(p.kind == p.VAR_KEYWORD for p in parameters.values()):
        return None
    made = inspect.signature(gym.make).parameters
    return {
        k
        for k, p in [*parameters.items(), *made.items()]
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and k not in ("self", "id")
    }


def check_env_kwargs(env_id: str, kwargs: dict, name: str = "env_kwargs", build: bool = True) -> None:
    """Every key of ``kwargs`` is an argument of ``env_id``; with ``build``, the environment is also made
    once, so that a bad value fails here with the environment's own message."""
    if not isinstance(kwargs, dict):
        raise ValueError(f"{name} must be a JSON object (a dict), got {type(kwargs).__name__}")
    known = env_arguments(env_id)
    for key in kwargs:
        if known is not None and key not in known:
            raise _unknown(key, known, name, env_id)
    if build:
        try:
            gym.make(env_id, **kwargs).close()
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"{name}: {' '.join(str(exc).split())}") from exc
