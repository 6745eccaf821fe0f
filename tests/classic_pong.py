"""Karpathy's pg-pong preprocessing, verbatim: the yardstick the course's version is tested against."""

import numpy as np


def classic_prepro(frame: np.ndarray) -> np.ndarray:
    """(210, 160, 3) uint8 screen -> (80, 80) array of 0/1, exactly as pg-pong.py's ``prepro``."""
    image = frame[35:195]
    image = image[::2, ::2, 0].copy()
    image[image == 144] = 0
    image[image == 109] = 0
    image[image != 0] = 1
    return image
