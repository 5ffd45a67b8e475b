"""
lightlab
========

A physically based validation suite for lighting models: a float64 radiometric renderer and
closed forms, compared against Mitsuba 3 reference renders of the same scene files.

The package is laid out along its data flow, one layer per folder, each importing only from the
layers before it (``tests/test_layers.py`` walks the imports and fails on an arrow back up):

- :mod:`lightlab.physics`        closed forms and models: radiometry, photometry, colour, lights,
  fog, the Phong illumination model, the BRDFs (knows no scene)
- :mod:`lightlab.io`             EXR and PNG files
- :mod:`lightlab.execution`      units of work on this process, local worker processes or a Dask
  cluster (knows no physics: what a worker sets up is handed in)
- :mod:`lightlab.scene`          scene files: schema, loader, meshes, the checks' names and needs
- :mod:`lightlab.render`         lightlab's renderer: camera, intersection, film, spectral rendering
- :mod:`lightlab.mitsuba_bridge` the only importer of mitsuba and drjit: translation, renders,
  references, measurements
- :mod:`lightlab.checks`         every verdict: the registry, the checks, comparison statistics,
  energy conservation, stability, the self-test
- :mod:`lightlab.results`        the measured run as a results document, the benchmark, the environment
- :mod:`lightlab.report`         the HTML page, built from the results document alone
- :mod:`lightlab.cli`            the ``lightlab`` command; :mod:`lightlab.testing` the helpers for
  users' own pytest suites
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
