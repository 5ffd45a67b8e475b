"""
CIE 171:2006 test cases
=======================

The analytical test cases of CIE 171:2006 ("Test cases to assess the accuracy of lighting
computer programs") as lightlab judges them:

- :mod:`lightlab.checks.cie171.exact`: the closed forms (point source, configuration factors,
  solid angles);
- :mod:`lightlab.checks.cie171.cases`: the cases as the standard states them, with its printed
  tables (table numbers and where they were read);
- :mod:`lightlab.checks.cie171.check`: the ``cie171`` check of a scene that names its case.
"""
