"""
Render
======

lightlab's own float64 ray-casting renderer: :mod:`.camera` (pinhole rays, the pixel footprint
rule), :mod:`.intersect` (ray/shape intersection), :mod:`.renderer` (shading, the film's edge
refinement, probes), :mod:`.spectral` (spectral scenes by their spectral terms), :mod:`.products`
(the EXR and PNG files a render writes).

May import: :mod:`lightlab.physics`, :mod:`lightlab.io`, :mod:`lightlab.scene`.
"""
