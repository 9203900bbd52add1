"""Reinforcement learning with collision-safe stops (stable-baselines3, extra ``rl``).

- `bdob_gym.rl.train`: `TrainConfig` and `train` (vectorised environments, checkpoints, resume,
  TensorBoard and CSV logs, an evaluation callback with the safety metrics);
- `bdob_gym.rl.evaluate`: scoring a saved policy (success, stops, false stops, collisions stopped,
  peak forces within the body-region limits) and an image strip or GIF of an episode.

Import the submodules explicitly: they import stable-baselines3 and torch.
"""

import sys

ALGORITHMS = ("ppo", "sac", "td3")  # here, light, for the command line's choices


def say(text: str) -> None:
    """One progress line on stderr (stdout is for results), shown before a step that takes a while."""
    print(text, file=sys.stderr, flush=True)
