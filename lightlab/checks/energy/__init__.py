"""
Energy conservation
===================

:mod:`.engine` computes a BRDF's directional and hemispherical albedo by adaptive quadrature, its
maximum over incidence, reciprocity and positivity, and the verdict (``lightlab energy``);
:mod:`.check` is the scene check ``energy`` built on it.
"""
