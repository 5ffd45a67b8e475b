"""
Mitsuba bridge
==============

The only part of lightlab that imports ``mitsuba`` or ``drjit``, and only when work needs them.

- :mod:`lightlab.mitsuba_bridge.variants` which Mitsuba variants are usable here; the LLVM probe
  that runs in a subprocess, because a too-old libLLVM aborts the whole process.
- :mod:`lightlab.mitsuba_bridge.runtime` imports Mitsuba and sets its variant (lazily, once).
- :mod:`lightlab.mitsuba_bridge.translate` scene file -> ``mi.load_dict`` (every Mitsuba name).
- :mod:`lightlab.mitsuba_bridge.plugin` lightlab's BRDFs as a Python ``mi.BSDF``.
- :mod:`lightlab.mitsuba_bridge.render` moment renders in float64-accumulated passes; probes.
- :mod:`lightlab.mitsuba_bridge.references` the reference cache and its provenance.
- :mod:`lightlab.mitsuba_bridge.bsdfs` Mitsuba's own BSDFs as lightlab BRDFs, and their sample weights.
- :mod:`lightlab.mitsuba_bridge.furnace` Mitsuba's white-furnace radiance of a BRDF.
- :mod:`lightlab.mitsuba_bridge.meters` Mitsuba's irradiance of small configurations (the stability suite's).
- :mod:`lightlab.mitsuba_bridge.cpu` the CPU features Dr.Jit compiles for.

Measures only: the verdicts on what it measures are :mod:`lightlab.checks`' (the audit, the white
furnace, the comparisons). May import the physics, the scene and the renderer layers.
"""
