"""
The validation report
=====================

Publishing, the second half of ``lightlab report``: a self-contained, offline HTML page built from a
results document alone (:mod:`lightlab.results`) and the EXR artefacts it references. This package
is the only home of the templating (Jinja2) and plotting (matplotlib) libraries.

Sections, each present only when the document has their data: summary (failures first, the
published colour values among the checks), inverse-square falloff / cosine law / radiance
invariance, energy conservation, image comparisons (spectral scenes badged beside the RGB ones),
colour and photometry (the CIE xy diagram, each light's photometric table, the published values),
shading models, error against run time, numerical stability, environment.

- :func:`build_page` (:mod:`lightlab.report.page`); :func:`build_energy_page` (``lightlab energy --html``); the parts: :mod:`lightlab.report.sections`
  (what each section shows), :mod:`lightlab.report.plots` (inline SVG), :mod:`lightlab.report.images`
  (PNG previews), ``templates/`` (the page, its CSS and JavaScript).

May import every layer below it (it reads the results document; lightlab.report.images reads the
EXR artefacts); nothing imports it but the CLI.
"""

from lightlab.report.energy_page import build_energy_page
from lightlab.report.page import build_page

__all__ = ["build_page", "build_energy_page"]
