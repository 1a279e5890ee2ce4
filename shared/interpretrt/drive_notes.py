"""Why a recorded drive is stored as not used, in words: the study protocol's drive rule.

One rule for both roads a live drive takes into the store: the gateway applies it when the
simulator reports a drive, and the simulator applies it when it stores a drive itself because
the gateway went away mid-drive. `drive_note` returns "" when nothing is wrong with the drive.
"""

from __future__ import annotations

import numpy as np

from interpretrt.demonstration import Demonstration


def drive_note(demonstration: Demonstration, *, interrupted: bool, min_steps: int) -> str:
    """Why a drive is stored as not used, in words; "" when nothing is wrong with it."""
    steps = len(demonstration)
    if interrupted:
        return (f"This drive was cut off before you pressed Stop ({steps} steps were "
                "recorded). It is kept as not used; move it to used if you want it.")
    if steps < min_steps:
        return (f"This drive is only {steps} steps long (less than {min_steps}), so it is kept "
                "as not used; move it to used if you want it.")
    if not np.any(demonstration.actions):
        return ("Nothing was pressed during this drive (no steering, gas or brake), so it is "
                "kept as not used.")
    return ""
