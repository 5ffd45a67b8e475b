"""
Shared set-up of the test session.

colour-science, which some tests import directly as an independent reference, changes numpy's print
options for the whole process on import (``np.set_printoptions(legacy="1.13")``), which would change the
output of doctests elsewhere depending on test order. It is imported once here, before any test module,
and the options are restored; later imports of it are cached and change nothing.
"""

from __future__ import annotations

import warnings

import numpy as np

_options = np.get_printoptions()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # its note that SciPy is absent
    import colour  # noqa: F401
np.set_printoptions(**_options)
