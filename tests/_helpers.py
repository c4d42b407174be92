"""Constants shared by several test files (not a test module)."""

import numpy as np

F = np.geomspace(0.5, 2000.0, 600)
W = 2 * np.pi * F
