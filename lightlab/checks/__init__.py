"""
The checks layer
================

Every verdict lightlab reports is made here. A scene declares its checks; :mod:`.registry` maps
each name to the function that evaluates it, what it needs in the scene and where its truth comes
from; :mod:`.context` holds what a scene's checks share (lightlab's renders and probes, the Mitsuba
references, each computed once); each check gives :mod:`.record` values with a status (pass, fail,
not_evaluated with its reason, error with its message), and :mod:`.summary` counts them once.
:mod:`.faults` and :mod:`.selftest` prove that each verdict can fail.

- Records and summary: :mod:`.record`, :mod:`.summary`.
- The registry and the shared run: :mod:`.registry`, :mod:`.context`.
- The checks: :mod:`.probes` (inverse_square, cosine_law, attenuation, falloff, probes),
  :mod:`.area_light`, :mod:`.images`, :mod:`.radiance_invariance`, :mod:`.fog`, :mod:`.shading`,
  :mod:`.ambient`, :mod:`.energy`, :mod:`.highlights`.
- Their own geometry and statistics (independent of the renderer): :mod:`.geometry`,
  :mod:`.statistics`.
- Planted faults and the self-test: :mod:`.faults`, :mod:`.selftest`.

May import the scene, the renderers (lightlab's and, lazily, the Mitsuba bridge), the comparison
statistics and the energy engine; nothing below imports it, except the suite and the CLI above.
"""
