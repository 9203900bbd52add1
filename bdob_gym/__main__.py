import sys

from bdob_gym.cli import main

sys.exit(main())
