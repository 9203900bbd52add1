"""Learned collision detectors and their data: labelled datasets from the simulation
(`bdob_gym.learn.dataset`), a supervised per-joint dilated CNN (``learned_cnn``) and an autoencoder trained
on collision-free motion only (``learned_ae``), behind the `bdob_gym.detectors.Detector` interface
(`bdob_gym.learn.detectors`).

    >>> from bdob_gym import detectors
    >>> det = detectors.make("learned_cnn", "panda")      # the weights shipped in the package
    >>> det = detectors.make("learned_ae", "ur5e", model="runs/learn/ae.npz")

Inference needs numpy and numba only; training (`bdob_gym.learn.train`) needs torch, from the ``learn``
extra. Importing this package imports neither.
"""

KINDS = ("learned_cnn", "learned_ae")
"""The learned detectors' names (also the kinds of model file)."""
SPLITS = ("train", "val", "test", "heldout")
"""Dataset splits (`bdob_gym.learn.dataset`)."""
HELDOUT_ROBOTS = ("ur5e", "kinova3", "jaco")
"""Robots kept out of training by default: the only 6-joint arm and two 7-joint arms of another maker."""
