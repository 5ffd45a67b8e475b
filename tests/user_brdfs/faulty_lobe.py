"""A Lambert lobe with planted faults, for the scale-out tests (tests/execution): at one value of
``kd`` it raises (a unit that fails), at another it kills the worker process it runs in, once
(``crash_marker``: the file it leaves behind so that the retry runs normally), and ``delay_s``
slows each evaluation down (so that a run can be interrupted part-way)."""

import os
import time

import numpy as np


class FaultyLambert:
    def __init__(self, kd=0.5, raise_at=-1.0, crash_at=-1.0, crash_marker="", delay_s=0.0):
        self.kd = float(kd)
        self.raise_at = float(raise_at)
        self.crash_at = float(crash_at)
        self.crash_marker = str(crash_marker)
        self.delay_s = float(delay_s)

    def eval(self, wi, wo):
        if self.kd == self.raise_at:
            raise ValueError(f"planted failure at kd = {self.kd:g}")
        if self.kd == self.crash_at and self.crash_marker and not os.path.exists(self.crash_marker):
            open(self.crash_marker, "w").close()
            os._exit(9)  # the worker process dies mid-unit, as when the OOM killer strikes
        if self.delay_s:
            time.sleep(self.delay_s)
        return np.full(len(wi), self.kd / np.pi)
