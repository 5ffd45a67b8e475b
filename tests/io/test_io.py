"""``lightlab.io``: OpenEXR round trips and corruption, the PNG writer, sRGB and the preview tone map.

The PNG checks decode the written bytes with a minimal independent decoder (chunk walk, CRC-32,
zlib and the five row filters); the sRGB checks use the IEC 61966-2-1 closed form written out here.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from lightlab.errors import LightlabError
from lightlab.io import replace_atomically
from lightlab.io.exr import METADATA_TYPES_KEY, read_exr, write_exr
from lightlab.io.png import LUMINANCE_WEIGHTS, auto_exposure, preview_png, srgb_encode, write_png

OpenEXR = pytest.importorskip("OpenEXR")

ROUND_OFF = 1e-12


def assert_names(exc: pytest.ExceptionInfo, path, *fragments: str) -> None:
    message = str(exc.value)
    assert str(path) in message, message
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message


def fail_replace(src, dst):
    raise OSError(28, "No space left on device")


class TestReplaceAtomically:
    def test_failing_writer_leaves_the_old_file_and_no_temporary(self, tmp_path):
        p = tmp_path / "a.bin"
        p.write_bytes(b"old")

        def half_then_fail(tmp):
            with open(tmp, "wb") as f:
                f.write(b"half")
            raise RuntimeError("disk on fire")

        with pytest.raises(RuntimeError, match="disk on fire"):
            replace_atomically(p, half_then_fail)
        assert p.read_bytes() == b"old"
        assert [q.name for q in tmp_path.iterdir()] == ["a.bin"]

    def test_new_file_has_ordinary_permissions(self, tmp_path):
        import os

        p = replace_atomically(tmp_path / "b.bin", lambda tmp: open(tmp, "wb").close())
        umask = os.umask(0)
        os.umask(umask)
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask


class TestExr:
    def test_float32_round_trip_is_exact(self, tmp_path):
        rng = np.random.default_rng(3)
        rgb = (rng.lognormal(size=(7, 11, 3)) * 10.0).astype(np.float32)
        rgb[0, 0] = [0.0, np.inf, -1.5]
        rgb[1, 2, 1] = np.nan
        back, meta = read_exr(write_exr(tmp_path / "a.exr", rgb))
        assert back.dtype == np.float32 and back.shape == (7, 11, 3)
        np.testing.assert_array_equal(back, rgb)  # NaN == NaN for assert_array_equal
        assert meta == {}

    def test_float64_is_rounded_to_nearest_float32(self, tmp_path):
        rgb = np.random.default_rng(4).random((3, 4, 3))
        back, _ = read_exr(write_exr(tmp_path / "a.exr", rgb))
        assert np.array_equal(back, rgb.astype(np.float32))

    def test_rows_and_channels_keep_their_places(self, tmp_path):
        rgb = np.zeros((2, 3, 3), np.float32)
        rgb[0, 2, 0] = 1.0  # top row, right column, red
        rgb[1, 0, 2] = 2.0  # bottom row, left column, blue
        write_exr(tmp_path / "a.exr", rgb)
        with OpenEXR.File(str(tmp_path / "a.exr"), separate_channels=True) as f:
            ch = f.channels()
            assert float(ch["R"].pixels[0, 2]) == 1.0 and float(ch["B"].pixels[1, 0]) == 2.0
            assert ch["R"].pixels.dtype == np.float32

    def test_metadata_round_trips_with_types(self, tmp_path):
        meta = {
            "scene": "cornell box – ünïcode",
            "spp": 4096,
            "seed": 2**40 + 1,  # beyond EXR's 32-bit int attribute
            "exposure": 0.1,  # not a float32
            "sigma": 1e-300,
            "empty": "",
            "looks_like_a_number": "42",
            "nan": float("nan"),
        }
        back, got = read_exr(write_exr(tmp_path / "a.exr", np.zeros((1, 1, 3)), meta))
        assert set(got) == set(meta)
        for key, value in meta.items():
            assert type(got[key]) is type(value), key
            if key == "nan":
                assert np.isnan(got[key])
            else:
                assert got[key] == value, key

    def test_metadata_are_plain_string_attributes(self, tmp_path):
        write_exr(tmp_path / "a.exr", np.zeros((1, 1, 3)), {"spp": 16})
        with OpenEXR.File(str(tmp_path / "a.exr"), header_only=True) as f:
            header = dict(f.header())  # copy inside the with: the File's header dies with it
        assert header["spp"] == "16"
        assert METADATA_TYPES_KEY in header

    def test_foreign_attributes_are_returned(self, tmp_path):
        p = tmp_path / "foreign.exr"
        header = {"type": OpenEXR.scanlineimage, "owner": "someone", "frames": 3, "gain": 0.5}
        OpenEXR.File(header, {"RGB": np.ones((2, 2, 3), np.float32)}).write(str(p))
        _, meta = read_exr(p)
        assert meta == {"owner": "someone", "frames": 3, "gain": 0.5}

    def test_rgba_and_half_files_read_as_float32_rgb(self, tmp_path):
        p = tmp_path / "rgba.exr"
        rgba = np.random.default_rng(5).random((3, 2, 4)).astype(np.float16)
        OpenEXR.File({"type": OpenEXR.scanlineimage}, {"RGBA": rgba}).write(str(p))
        rgb, _ = read_exr(p)
        assert rgb.dtype == np.float32
        np.testing.assert_array_equal(rgb, rgba[..., :3].astype(np.float32))

    @pytest.mark.parametrize("key", ["channels", "compression", "dataWindow", METADATA_TYPES_KEY, ""])
    def test_reserved_keys_are_refused(self, tmp_path, key):
        with pytest.raises(ValueError):
            write_exr(tmp_path / "a.exr", np.zeros((1, 1, 3)), {key: "x"})

    def test_numpy_scalars_come_back_as_python_numbers(self, tmp_path):
        meta = {"a": np.int64(7), "b": np.float64(0.1), "c": np.float32(0.1)}
        _, got = read_exr(write_exr(tmp_path / "a.exr", np.zeros((1, 1, 3)), meta))
        assert got == {"a": 7, "b": 0.1, "c": float(np.float32(0.1))}
        assert [type(got[k]) for k in "abc"] == [int, float, float]

    @pytest.mark.parametrize("value", [True, np.bool_(False), None, [1, 2], 1j])
    def test_other_value_types_are_refused(self, tmp_path, value):
        with pytest.raises(TypeError):
            write_exr(tmp_path / "a.exr", np.zeros((1, 1, 3)), {"k": value})

    @pytest.mark.parametrize("shape", [(4, 4), (4, 4, 4), (0, 4, 3), (4, 4, 3, 1)])
    def test_bad_shapes_are_refused(self, tmp_path, shape):
        with pytest.raises(ValueError):
            write_exr(tmp_path / "a.exr", np.zeros(shape))

    def test_failed_replace_keeps_the_existing_file(self, tmp_path, monkeypatch):
        p = write_exr(tmp_path / "a.exr", np.ones((2, 2, 3)), {"v": "old"})
        before = p.read_bytes()
        monkeypatch.setattr("lightlab.io.os.replace", fail_replace)
        with pytest.raises(LightlabError) as exc:
            write_exr(p, np.zeros((5, 5, 3)), {"v": "new"})
        assert_names(exc, p, "No space left")
        assert p.read_bytes() == before
        assert [q.name for q in tmp_path.iterdir()] == ["a.exr"]

    def test_writer_failing_mid_write_keeps_the_existing_file(self, tmp_path, monkeypatch):
        p = write_exr(tmp_path / "a.exr", np.ones((2, 2, 3)), {"v": "old"})
        real_file = OpenEXR.File

        class HalfWritten:
            def __init__(self, *args, **kwargs):
                self._real = real_file(*args, **kwargs)

            def write(self, path):
                self._real.write(path)
                with open(path, "r+b") as f:
                    f.truncate(40)
                raise RuntimeError("Cannot write image file: I/O error")

        monkeypatch.setattr(OpenEXR, "File", HalfWritten)
        with pytest.raises(LightlabError) as exc:
            write_exr(p, np.zeros((5, 5, 3)), {"v": "new"})
        assert_names(exc, p, "cannot write")
        monkeypatch.undo()
        rgb, meta = read_exr(p)
        assert rgb.shape == (2, 2, 3) and meta == {"v": "old"}
        assert [q.name for q in tmp_path.iterdir()] == ["a.exr"]

    def test_missing_folder(self, tmp_path):
        with pytest.raises(LightlabError) as exc:
            write_exr(tmp_path / "no" / "a.exr", np.zeros((1, 1, 3)))
        assert_names(exc, tmp_path / "no" / "a.exr", "cannot write")

    def test_missing_file(self, tmp_path):
        with pytest.raises(LightlabError) as exc:
            read_exr(tmp_path / "nope.exr")
        assert_names(exc, tmp_path / "nope.exr", "not found")

    @pytest.mark.parametrize("data", [b"", b"garbage, not an image", b"\x89PNG\r\n\x1a\n" + bytes(100)])
    def test_non_exr_files(self, tmp_path, data):
        p = tmp_path / "bad.exr"
        p.write_bytes(data)
        with pytest.raises(LightlabError) as exc:
            read_exr(p)
        assert_names(exc, p, "not an OpenEXR file")

    @pytest.mark.parametrize("fraction", [0.02, 0.1, 0.5, 0.9, 0.999])
    def test_truncated_files(self, tmp_path, fraction, capfd):
        p = write_exr(tmp_path / "a.exr", np.random.default_rng(6).random((64, 32, 3)), {"k": "v"})
        data = p.read_bytes()
        p.write_bytes(data[: max(4, int(len(data) * fraction))])
        capfd.readouterr()
        with pytest.raises(LightlabError) as exc:
            read_exr(p)
        assert_names(exc, p, "EXR")
        # OpenEXR's own complaints on stdout/stderr are captured into the message, not printed
        # (a command's stdout may be a JSON report).
        assert capfd.readouterr() == ("", "")

    def test_corrupted_after_the_magic_number(self, tmp_path):
        p = write_exr(tmp_path / "a.exr", np.ones((8, 8, 3)))
        data = bytearray(p.read_bytes())
        data[4:60] = bytes(range(56))
        p.write_bytes(bytes(data))
        with pytest.raises(LightlabError) as exc:
            read_exr(p)
        assert_names(exc, p, "corrupted")

    def test_no_rgb_channels(self, tmp_path):
        p = tmp_path / "depth.exr"
        OpenEXR.File({"type": OpenEXR.scanlineimage}, {"Z": np.ones((2, 2), np.float32)}).write(str(p))
        with pytest.raises(LightlabError) as exc:
            read_exr(p)
        assert_names(exc, p, "no R, G, B channels", "Z")


def decode_png(data: bytes) -> tuple[dict, np.ndarray]:
    """Minimal PNG decoder, written here: 8-bit RGB, non-interlaced, the five row filters; checks CRCs."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert crc == zlib.crc32(kind + body), kind
        chunks.append((kind, body))
        pos += 12 + length
    assert chunks[0][0] == b"IHDR" and chunks[-1] == (b"IEND", b"")
    width, height, depth, colour, comp, filt, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    ihdr = dict(width=width, height=height, depth=depth, colour=colour, comp=comp, filter=filt, interlace=interlace)
    raw = zlib.decompress(b"".join(body for kind, body in chunks if kind == b"IDAT"))
    stride = 1 + 3 * width
    assert len(raw) == height * stride
    # undo each row's filter (PNG spec section 7.3: None, Sub, Up, Average, Paeth; 3 bytes per pixel)
    out = np.zeros((height, 3 * width), dtype=np.int64)
    for r in range(height):
        kind, line = raw[r * stride], np.frombuffer(raw[r * stride + 1 : (r + 1) * stride], np.uint8).astype(np.int64)
        up = out[r - 1] if r else np.zeros(3 * width, np.int64)
        assert kind in (0, 1, 2, 3, 4), kind
        for i in range(3 * width):
            a = out[r, i - 3] if i >= 3 else 0
            b, c = up[i], (up[i - 3] if i >= 3 else 0)
            if kind == 0:
                pred = 0
            elif kind == 1:
                pred = a
            elif kind == 2:
                pred = b
            elif kind == 3:
                pred = (a + b) // 2
            else:
                p_ = a + b - c
                pa, pb, pc = abs(p_ - a), abs(p_ - b), abs(p_ - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            out[r, i] = (line[i] + pred) % 256
    pixels = out.astype(np.uint8).reshape(height, width, 3)
    return ihdr, pixels


def srgb_closed_form(x: float) -> float:
    """IEC 61966-2-1: V = 12.92 L for L <= 0.0031308, else 1.055 L^(1/2.4) - 0.055."""
    return 12.92 * x if x <= 0.0031308 else 1.055 * x ** (1 / 2.4) - 0.055


class TestPng:
    def test_written_bytes_decode_to_the_input(self, tmp_path):
        rgb8 = np.random.default_rng(7).integers(0, 256, size=(13, 17, 3), dtype=np.uint8)
        ihdr, pixels = decode_png(write_png(tmp_path / "a.png", rgb8).read_bytes())
        assert ihdr == dict(width=17, height=13, depth=8, colour=2, comp=0, filter=0, interlace=0)
        assert np.array_equal(pixels, rgb8)

    def test_one_pixel(self, tmp_path):
        _, pixels = decode_png(write_png(tmp_path / "a.png", np.array([[[1, 2, 3]]], np.uint8)).read_bytes())
        assert pixels.tolist() == [[[1, 2, 3]]]

    @pytest.mark.parametrize(
        "image",
        [
            np.zeros((2, 2, 3)),
            np.zeros((2, 2, 4), np.uint8),
            np.zeros((2, 2), np.uint8),
            np.zeros((0, 2, 3), np.uint8),
        ],
    )
    def test_bad_images_are_refused(self, tmp_path, image):
        with pytest.raises(ValueError):
            write_png(tmp_path / "a.png", image)
        assert not (tmp_path / "a.png").exists()

    def test_failed_replace_keeps_the_existing_file(self, tmp_path, monkeypatch):
        p = write_png(tmp_path / "a.png", np.zeros((1, 1, 3), np.uint8))
        before = p.read_bytes()
        monkeypatch.setattr("lightlab.io.os.replace", fail_replace)
        with pytest.raises(LightlabError) as exc:
            write_png(p, np.full((4, 4, 3), 255, np.uint8))
        assert_names(exc, p, "No space left")
        assert p.read_bytes() == before
        assert [q.name for q in tmp_path.iterdir()] == ["a.png"]


class TestSrgbEncode:
    @pytest.mark.parametrize("x", [0.0, 0.0031308, 0.5, 1.0, 1e-4, 0.18, 0.9])
    def test_matches_the_standard(self, x):
        assert float(srgb_encode(x)) == pytest.approx(srgb_closed_form(x), rel=ROUND_OFF, abs=ROUND_OFF)

    def test_known_values(self):
        assert float(srgb_encode(0.0)) == 0.0
        assert float(srgb_encode(1.0)) == pytest.approx(1.0, rel=ROUND_OFF)
        assert float(srgb_encode(0.0031308)) == pytest.approx(0.040449936, rel=1e-8)
        assert float(srgb_encode(0.5)) == pytest.approx(0.735356983, rel=1e-8)

    def test_nearly_continuous_and_increasing(self):
        # The two pieces meet at 0.0031308 to within the standard's rounding (about 1e-8).
        below, above = srgb_encode([0.0031308, np.nextafter(0.0031308, 1)])
        assert abs(above - below) < 1e-7
        x = np.linspace(0, 1, 10001)
        assert np.all(np.diff(srgb_encode(x)) > 0)

    def test_clips_and_keeps_shape_and_nan(self):
        out = srgb_encode(np.array([[-1.0, 2.0, np.nan]]))
        assert out.shape == (1, 3) and out[0, 0] == 0.0 and np.isnan(out[0, 2])
        assert out[0, 1] == pytest.approx(1.0, rel=ROUND_OFF)  # 1.055 - 0.055 rounds to 1 - 2^-53


class TestPreviewPng:
    def test_tone_map_is_exposure_clip_srgb_round(self, tmp_path):
        linear = np.array([[[0.0, 0.001, 0.02], [0.18, 0.5, 1.0], [2.0, -0.5, np.inf]]])
        for exposure in (0.0, 1.0, -2.0):
            _, pixels = decode_png(preview_png(tmp_path / "p.png", linear, exposure).read_bytes())
            expected = [
                [[round(255 * srgb_closed_form(min(max(v * 2.0**exposure, 0.0), 1.0))) for v in px] for px in row]
                for row in linear.tolist()
            ]
            assert pixels.tolist() == expected, exposure

    def test_nan_is_never_written(self, tmp_path):
        linear = np.zeros((2, 2, 3))
        linear[1, 1, 1] = np.nan
        with pytest.raises(ValueError, match="NaN"):
            preview_png(tmp_path / "p.png", linear)
        assert not (tmp_path / "p.png").exists()

    def test_bad_exposure_and_shape(self, tmp_path):
        with pytest.raises(ValueError):
            preview_png(tmp_path / "p.png", np.zeros((2, 2, 3)), exposure=np.inf)
        with pytest.raises(ValueError):
            preview_png(tmp_path / "p.png", np.zeros((2, 2)))


class TestAutoExposure:
    def test_maps_the_luminance_percentile_to_one(self):
        rng = np.random.default_rng(8)
        img = rng.lognormal(size=(32, 32, 3))
        y = img @ np.array([0.2126, 0.7152, 0.0722])
        e = auto_exposure(img, percentile=99.0)
        assert np.percentile(y * 2.0**e, 99.0) == pytest.approx(1.0, rel=ROUND_OFF)
        assert LUMINANCE_WEIGHTS == (0.2126, 0.7152, 0.0722) and sum(LUMINANCE_WEIGHTS) == pytest.approx(1.0)

    def test_black_image(self):
        assert auto_exposure(np.zeros((4, 4, 3))) == 0.0
