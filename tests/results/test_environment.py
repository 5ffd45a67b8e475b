"""``lightlab doctor``: the environment check, the LLVM probe in a subprocess and its cache."""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys

import pytest

from lightlab.mitsuba_bridge.variants import LLVMProbe, MitsubaProbe, preferred_variant, usable_variants


def run_lightlab(*args: str, env_extra: dict | None = None, cache_dir=None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("DRJIT_LIBLLVM_PATH", None)
    if cache_dir is not None:
        env["LIGHTLAB_CACHE_DIR"] = str(cache_dir)
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "lightlab", *args], capture_output=True, text=True, env=env, timeout=300)


class TestDoctor:
    def test_setup_gives_a_working_llvm_variant(self, tmp_path):
        # The set-up (scripts/setup.sh) installs libllvm19 where libLLVM < 16 is all there is, so after
        # it llvm_ad_rgb must really run a min/max kernel.
        proc = run_lightlab("doctor", "--json", cache_dir=tmp_path)
        assert proc.returncode == 0, proc.stderr
        env = json.loads(proc.stdout)
        assert env["llvm"]["status"] == "works", env["llvm"]
        assert int(env["llvm"]["version"].split(".")[0]) >= 16
        assert "llvm_ad_rgb" in env["usable_variants"]
        assert env["preferred_variant"] == "llvm_ad_rgb"
        for name in ("numpy", "mitsuba", "drjit", "colour-science", "OpenEXR"):
            assert env["packages"][name], name
        assert env["python"].startswith("3.")

    def test_missing_libllvm_falls_back_to_scalar_with_the_fix(self, tmp_path):
        proc = run_lightlab("doctor", "--json", cache_dir=tmp_path,
                            env_extra={"DRJIT_LIBLLVM_PATH": str(tmp_path / "no-such-libLLVM.so")})
        assert proc.returncode == 0  # scalar_rgb is still usable
        env = json.loads(proc.stdout)
        assert env["llvm"]["status"] == "unavailable"
        assert env["preferred_variant"] == "scalar_rgb"
        assert not any(v.startswith("llvm_") for v in env["usable_variants"])
        assert "libllvm19" in env["fix"]
        assert "libllvm19" in proc.stderr or "libllvm19" in " ".join(env["warnings"])

    @pytest.mark.skipif(not glob.glob("/usr/lib/*/libLLVM-15.so*"),
                        reason="no libLLVM 15 on this machine to reproduce the abort with")
    def test_libllvm15_abort_is_contained(self, tmp_path):
        lib = sorted(glob.glob("/usr/lib/*/libLLVM-15.so*"))[0]
        proc = run_lightlab("doctor", "--json", cache_dir=tmp_path, env_extra={"DRJIT_LIBLLVM_PATH": lib})
        assert proc.returncode == 0, proc.stderr
        env = json.loads(proc.stdout)
        assert env["llvm"]["status"] == "aborted"
        assert env["llvm"]["returncode"] < 0
        assert env["llvm"]["version"].startswith("15.")
        assert env["preferred_variant"] == "scalar_rgb"

    def test_probe_answer_is_cached_per_library(self, tmp_path):
        first = json.loads(run_lightlab("doctor", "--json", cache_dir=tmp_path).stdout)
        second = json.loads(run_lightlab("doctor", "--json", cache_dir=tmp_path).stdout)
        assert first["llvm"]["cached"] is False
        assert second["llvm"]["cached"] is True
        assert second["llvm"]["status"] == first["llvm"]["status"]
        # another library path is another cache entry, probed afresh
        other = json.loads(run_lightlab("doctor", "--json", cache_dir=tmp_path,
                                        env_extra={"DRJIT_LIBLLVM_PATH": str(tmp_path / "x.so")}).stdout)
        assert other["llvm"]["cached"] is False

    def test_human_output_names_the_variant(self, tmp_path):
        proc = run_lightlab("doctor", cache_dir=tmp_path)
        assert "preferred       llvm_ad_rgb" in proc.stdout


class TestVariantChoice:
    MITSUBA = MitsubaProbe("3.9.1", ("scalar_rgb", "scalar_spectral", "llvm_ad_rgb", "cuda_ad_rgb"), False, "")

    def test_llvm_preferred_when_it_works(self):
        usable = usable_variants(self.MITSUBA, LLVMProbe("works", 0, None, "19.1.7", ""))
        assert usable == ["scalar_rgb", "scalar_spectral", "llvm_ad_rgb"]
        assert preferred_variant(usable) == "llvm_ad_rgb"
        assert preferred_variant(usable, spectral=True) == "scalar_spectral"

    def test_no_mitsuba_no_variant(self):
        none = MitsubaProbe(None, (), False, "")
        assert preferred_variant(usable_variants(none, LLVMProbe("works", 0, None, None, ""))) is None


class TestCommandLine:
    def test_bad_argument_is_one_line_and_status_2(self):
        proc = run_lightlab("doctor", "--frobnicate")
        assert proc.returncode == 2
        assert proc.stderr.strip().count("\n") == 0
        assert "--frobnicate" in proc.stderr
        assert "Traceback" not in proc.stderr

    def test_unknown_command(self):
        proc = run_lightlab("frobnicate")
        assert proc.returncode == 2
        assert "frobnicate" in proc.stderr and "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------------------------
# CPU features (what Dr.Jit compiles its kernels for)
# ---------------------------------------------------------------------------------------------
SAMPLE_CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
flags\t\t: fpu vme de pse tsc msr sse sse2 ssse3 fma cx16 sse4_1 sse4_2 avx f16c avx2 bmi2

processor\t: 1
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC 7B13
flags\t\t: fpu vme de pse tsc msr sse sse2 ssse3 fma cx16 sse4_1 sse4_2 avx f16c avx2 bmi2
"""


def test_cpu_features_parsed_from_a_cpuinfo_text(tmp_path):
    from lightlab.mitsuba_bridge.cpu import CPU_FEATURES, cpu_features, parse_cpuinfo

    info = parse_cpuinfo(SAMPLE_CPUINFO)
    assert info["model"] == "AMD EPYC 7B13"
    assert info["features"] == {"avx2": True, "avx512f": False, "fma": True}
    assert "reason" not in info
    avx512 = SAMPLE_CPUINFO.replace("avx2 bmi2", "avx2 bmi2 avx512f avx512dq avx512vl")
    assert parse_cpuinfo(avx512)["features"]["avx512f"] is True
    # a file with another layout (no flags line: not x86) or none at all: "unknown" with the reason
    no_flags = parse_cpuinfo("processor : 0\nBogoMIPS : 50.00\n")
    assert set(no_flags["features"].values()) == {"unknown"} and "flags" in no_flags["reason"]
    missing = cpu_features(str(tmp_path / "no-cpuinfo"))
    assert set(missing["features"]) == set(CPU_FEATURES) and set(missing["features"].values()) == {"unknown"}
    assert "cannot read" in missing["reason"] and isinstance(missing["model"], str)
    path = tmp_path / "cpuinfo"
    path.write_text(SAMPLE_CPUINFO)
    assert cpu_features(str(path))["features"] == info["features"]


@pytest.mark.skipif(not os.path.exists("/proc/cpuinfo"), reason="no /proc/cpuinfo (not Linux)")
def test_real_cpu_features_are_booleans():
    from lightlab.mitsuba_bridge.cpu import CPU_FEATURES, cpu_features, format_cpu_features

    info = cpu_features()
    assert isinstance(info["model"], str) and info["model"]
    assert set(info["features"]) == set(CPU_FEATURES)
    import platform

    if platform.machine() in ("x86_64", "AMD64"):
        assert all(isinstance(v, bool) for v in info["features"].values()), info
    assert "avx2" in format_cpu_features(info)


def test_doctor_reports_cpu_features(tmp_path):
    proc = run_lightlab("doctor", "--json", cache_dir=tmp_path)
    env = json.loads(proc.stdout)
    assert isinstance(env["cpu"], str)  # the model name, as results files record it
    assert set(env["cpu_features"]["features"]) == {"avx2", "avx512f", "fma"}
    assert env["cpu_features"]["model"] == env["cpu"] or env["cpu_features"].get("reason")
    text = run_lightlab("doctor", cache_dir=tmp_path).stdout
    assert "cpu features" in text and "avx512f" in text
