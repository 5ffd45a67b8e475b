"""
Physics
=======

The closed forms and models lightlab is built on, knowing nothing of scene files, renderers or
verdicts: :mod:`.arrays` (the array namespace shared with Dr.Jit, float32/float64), :mod:`.radiometry`
(irradiance, intensity, radiance, solid angle), :mod:`.photometry` (K_m, V(lambda), unit conversion),
:mod:`.colour` (spectra, CIE XYZ, chromaticity, sRGB: the one home of colour-science and of both
sRGB matrices), :mod:`.lights`, :mod:`.fog`, :mod:`.illumination` (the Phong illumination model) and
:mod:`.brdfs`.

May import: numpy, mpmath, colour-science (in :mod:`.colour` only), :mod:`lightlab.errors`.
"""
