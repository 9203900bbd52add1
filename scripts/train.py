"""Train a reach policy with a collision-safe stop: the same as ``bdob-gym train`` (see ``--help``).

python scripts/train.py --env bdob_gym/PandaReach-v0 --algo ppo --detector bdob --out runs/rl/ppo
"""

import sys

from bdob_gym.cli import main

if __name__ == "__main__":
    sys.exit(main(["train", *sys.argv[1:]]))
