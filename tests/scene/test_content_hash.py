"""A scene's content hash is computed from canonical inputs only (file bytes and an explicit
derivation version), never from floats computed at run time, so a committed reference is fresh on
every CPU (the last bits of numpy's exp/log/pow differ between AVX2 and AVX-512 machines)."""

from __future__ import annotations

import hashlib
import tomllib

import numpy as np
import pytest

import lightlab.physics.colour as colour
import lightlab.physics.photometry as photometry
import lightlab.scene.loader as loader
from lightlab.scene.loader import REFERENCE_SCENES_DIR, load_scene

DERIVED_SCENES = ("photometric_point", "spectral_area", "spectral_blackbody")


def _canonical(path) -> bytes:
    """What the hash reads of a scene file: its parsed content as canonical text (loader.canonical_render_text)."""
    return loader.canonical_render_text(tomllib.loads(path.read_text()))


def _sha(*parts: bytes) -> str:
    digest = hashlib.sha256()
    for p in parts:
        digest.update(hashlib.sha256(p).digest())
    return digest.hexdigest()


def test_recipe_of_the_shipped_scenes():
    """RGB scenes: SHA-256 over the SHA-256 of the file's canonical text. Scenes with derived colours:
    the same, then the ASCII text of the derivation version."""
    raw = _canonical(REFERENCE_SCENES_DIR / "lambert_sphere.toml")
    assert load_scene("lambert_sphere").content_hash == _sha(raw)
    for name in DERIVED_SCENES:
        raw = _canonical(REFERENCE_SCENES_DIR / f"{name}.toml")
        digest = hashlib.sha256(hashlib.sha256(raw).digest())
        digest.update(f"lightlab-derivation-version:{loader.DERIVATION_VERSION}".encode())
        assert load_scene(name).content_hash == digest.hexdigest(), name


def test_hash_ignores_last_bit_changes_of_derived_colours(monkeypatch):
    """What another CPU may change (the last bit of a derived float) leaves the hash alone."""
    before = {name: load_scene(name).content_hash for name in DERIVED_SCENES}

    monkeypatch.setattr(photometry, "K_D65", float(np.nextafter(photometry.K_D65, np.inf)))
    real_blackbody = colour.Spectrum.blackbody.__func__
    real_illuminant = colour.Spectrum.illuminant.__func__

    def one_ulp_up(spectrum):
        return colour.Spectrum.from_samples(spectrum.wavelengths, np.nextafter(np.asarray(spectrum.values), np.inf))

    monkeypatch.setattr(colour.Spectrum, "blackbody", classmethod(lambda cls, *a, **k: one_ulp_up(real_blackbody(cls, *a, **k))))
    monkeypatch.setattr(colour.Spectrum, "illuminant", classmethod(lambda cls, *a, **k: one_ulp_up(real_illuminant(cls, *a, **k))))

    after = {}
    for name in DERIVED_SCENES:
        scene = load_scene(name)
        after[name] = scene.content_hash
    assert after == before
    # the perturbation did reach the scene (else the test proves nothing)
    perturbed = load_scene("spectral_blackbody").spectra
    monkeypatch.undo()
    plain = load_scene("spectral_blackbody").spectra
    assert any(a.spectrum.values != b.spectrum.values for a, b in zip(perturbed, plain))


def test_hash_follows_the_file_bytes_and_the_derivation_version(tmp_path, monkeypatch):
    src = (REFERENCE_SCENES_DIR / "spectral_blackbody.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(src)
    h1 = load_scene(path).content_hash
    assert load_scene(path).content_hash == h1

    path.write_text(src + "\n# a comment is not a change of what is rendered\n")
    assert load_scene(path).content_hash == h1
    path.write_text(src.replace("temperature = 3000.0", "temperature = 3001.0"))
    h2 = load_scene(path).content_hash
    assert h2 != h1

    path.write_text(src)
    monkeypatch.setattr(loader, "DERIVATION_VERSION", loader.DERIVATION_VERSION + 1)
    h3 = load_scene(path).content_hash
    assert h3 not in (h1, h2)
    # RGB scenes do not depend on the derivation version: their references stay fresh
    raw = _canonical(REFERENCE_SCENES_DIR / "lambert_sphere.toml")
    assert load_scene("lambert_sphere").content_hash == _sha(raw)


# The derived colours of the shipped scenes with DERIVATION_VERSION 1, to 9 significant digits:
# (number of samples, first nm, last nm, sum of values, max value) per spectrum, the grey level per
# photometric RGB light. Rounding differences between CPUs are ~1e-16 relative; a change of the
# derivation (a constant, a table) moves these far more than the rtol of 1e-8 below.
DERIVED_AT_VERSION = {
    1: {
        "photometric_point": {"lights[0].luminous_intensity": (0.542227734,)},
        "spectral_area": {"lights[0].radiance": (471, 360.0, 830.0, 78.3753763, 0.235624),
                          "lights[1].intensity": (3, 695.0, 705.0, 100.0, 100.0)},
        "spectral_blackbody": {"shapes[0].bsdf.kd": (9, 380.0, 780.0, 3.3, 0.75),
                               "shapes[1].bsdf.kd": (8, 380.0, 780.0, 2.75, 0.7),
                               "lights[0].intensity": (471, 360.0, 830.0, 464.30992, 1.87699717)},
    },
}


def test_derivation_change_needs_a_version_bump(monkeypatch):
    """Tripwire: the hash no longer sees derived floats, so a change of how colours are derived must
    bump DERIVATION_VERSION (and re-render the spectral/photometric references), recorded here."""
    version = loader.DERIVATION_VERSION
    assert version in DERIVED_AT_VERSION, (
        f"DERIVATION_VERSION {version} has no recorded derived colours: add them to DERIVED_AT_VERSION")
    captured: list = []
    real = loader._has_derived_colours
    monkeypatch.setattr(loader, "_has_derived_colours", lambda colours: captured.append(list(colours)) or real(colours))
    for name, want in DERIVED_AT_VERSION[version].items():
        captured.clear()
        load_scene(name)
        got = {}
        for key, value in captured[-1]:
            if isinstance(value, loader._PhotometricRGB):
                assert len(set(value)) == 1
                got[key] = (value[0],)
            elif not isinstance(value, tuple):
                v = np.asarray(value.values)
                got[key] = (len(v), value.wavelengths[0], value.wavelengths[-1], float(v.sum()), float(v.max()))
        assert got.keys() == want.keys(), name
        for key in want:
            assert got[key] == pytest.approx(want[key], rel=1e-8), (
                f"{name} {key}: derived colour changed ({got[key]} vs {want[key]}): bump "
                "lightlab.scene.loader.DERIVATION_VERSION, record the new values and re-render the references")
