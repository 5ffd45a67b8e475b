"""``lightlab energy`` as a user runs it, against Mitsuba's sample-weight estimates of the same angles.

    .venv/bin/python benchmarks/energy_cli.py [--repeats 7] [--samples 1000000] [--json FILE]

Measures, on this machine:

1. the whole process ``lightlab energy beckmann --param alpha=0.5 --angles 0,1,...,89 --json``
   (interpreter start, imports, the curve at the 90 angles, the maximum and the verdict): the
   median wall time of ``--repeats`` runs after one untimed run (which also writes the bytecode
   caches a user's second run finds), and the same with ``--hemispherical``;
2. in-process, the analysis alone (:func:`lightlab.checks.energy.engine.analyse_brdf`), median;
3. Mitsuba's estimate of the same 90 directional albedos: lightlab's Beckmann BRDF as a Mitsuba
   BSDF (:func:`lightlab.mitsuba_bridge.plugin.bsdf_object`), ``--samples`` sample weights per
   angle (:func:`lightlab.mitsuba_bridge.bsdfs.albedo_sampler`), after one warm-up angle that
   compiles the kernel;

and prints the speed-up against the target (at least 15x). A benchmark: it prints figures and
asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

ANGLES = ",".join(str(a) for a in range(90))
COMMAND = ["energy", "beckmann", "--param", "alpha=0.5", "--angles", ANGLES, "--json"]
TARGET = 15.0


def _process_seconds(args: list[str], repeats: int) -> float:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as a user runs it: bytecode cached after the first run
    run = [sys.executable, "-m", "lightlab", *args]
    subprocess.run(run, capture_output=True, check=True, env=env)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(run, capture_output=True, check=True, env=env)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()

    from lightlab.checks.energy.engine import analyse_brdf
    from lightlab.mitsuba_bridge.bsdfs import albedo_sampler
    from lightlab.mitsuba_bridge.plugin import bsdf_object
    from lightlab.mitsuba_bridge.runtime import mitsuba
    from lightlab.physics.brdfs import make_brdf

    whole = _process_seconds(COMMAND, args.repeats)
    hemi = _process_seconds(COMMAND + ["--hemispherical"], args.repeats)
    brdf = make_brdf("beckmann", alpha=0.5)
    angles = list(range(90))
    analyse_brdf(brdf, angles, hemispherical=False)
    inner = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        analyse_brdf(brdf, angles, hemispherical=False)
        inner.append(time.perf_counter() - t0)
    mi = mitsuba(None)
    bsdf = bsdf_object(mi, make_brdf("beckmann", kd=0.0, ks=1.0, alpha=0.5))
    albedo_sampler(mi, bsdf, 0.3, 1 << 22)(args.samples, 1)  # compiles the kernel
    t0 = time.perf_counter()
    for k, a in enumerate(angles):
        albedo_sampler(mi, bsdf, math.radians(a), 1 << 22)(args.samples, 10 + k)
    mitsuba_s = time.perf_counter() - t0
    figures = {"lightlab_energy_process_s": whole, "lightlab_energy_hemispherical_process_s": hemi,
               "analysis_s": statistics.median(inner), "mitsuba_s": mitsuba_s, "samples_per_angle": args.samples,
               "speedup": mitsuba_s / whole, "target": TARGET}
    print(f"lightlab energy (90 angles, whole process, median of {args.repeats}): {whole:.3f} s "
          f"(with --hemispherical {hemi:.3f} s; the analysis alone {figures['analysis_s'] * 1e3:.0f} ms)")
    print(f"Mitsuba, {args.samples:.0e} sample weights at each of the 90 angles: {mitsuba_s:.2f} s")
    print(f"speed-up {figures['speedup']:.1f}x (target {TARGET:g}x: {'met' if figures['speedup'] >= TARGET else 'missed'})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=1)


if __name__ == "__main__":
    main()
