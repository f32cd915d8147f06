"""The stages' interpreter pins torch's CPU kernels (pipeline/python.sh; issue 25, item 7):
a tiny real training through it gives the same bytes on an AVX-512 CPU and on a simulated AVX2-only
one; with LATENTCGAN_CPU_KERNELS=native it does not (where the CPU has AVX-512)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

WORKER = Path(__file__).with_name("cpu_kernels_worker.py")
#: A CPU without AVX-512, simulated by capping every kernel dispatcher at AVX2 (as in
#: benchmarks/cpu_determinism.py and reports/cpu_determinism.md).
AVX2_MACHINE = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
}
KNOBS = (*AVX2_MACHINE, "MKL_CBWR", "LATENTCGAN_CPU_KERNELS")


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in KNOBS}
    # the test's own interpreter (python.sh would find the same .venv); one thread like the stages
    env.update(LATENTCGAN_PYTHON=sys.executable, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return {**env, **extra}


def _train(tmp_path: Path, runs: dict[str, dict[str, str]]) -> dict[str, dict]:
    """The worker's tiny training through ``sh pipeline/python.sh`` once per run (name: extra
    environment), the runs side by side: each one's model md5 and the capability torch picked."""
    procs = {}
    for name, extra in runs.items():
        out = tmp_path / name
        out.mkdir()
        cmd = ["sh", str(REPO / "pipeline" / "python.sh"), str(WORKER), str(out)]
        procs[name] = subprocess.Popen(
            cmd, cwd=REPO, env=_env(**extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
    results = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        if proc.returncode != 0:
            pytest.fail(f"{name}: exited {proc.returncode}\n{stderr.decode()[-4000:]}")
        results[name] = json.loads(stdout.decode().strip().splitlines()[-1])
    return results


def test_pinned_training_gives_the_same_bytes_with_or_without_avx512(tmp_path):
    r = _train(tmp_path, {"this_cpu": {}, "avx2_machine": AVX2_MACHINE})
    assert r["this_cpu"]["capability"] == r["avx2_machine"]["capability"] == "AVX2"
    assert r["this_cpu"]["md5"] == r["avx2_machine"]["md5"]


def test_native_kernels_give_other_bytes_on_an_avx512_cpu(tmp_path):
    if not _has_avx512():
        pytest.skip(
            "this CPU has no AVX-512 (no avx512f/bw/dq/vl in /proc/cpuinfo): unpinned, torch "
            "picks the AVX2 kernels here too, nothing to tell apart"
        )
    native = {"LATENTCGAN_CPU_KERNELS": "native"}
    r = _train(tmp_path, {"this_cpu": native, "avx2_machine": {**native, **AVX2_MACHINE}})
    assert (r["this_cpu"]["capability"], r["avx2_machine"]["capability"]) == ("AVX512", "AVX2")
    # if this fails, the AVX-512 and AVX2 kernels agree at this size and the pinned test above
    # proves nothing: widen the worker's convolutions
    assert r["this_cpu"]["md5"] != r["avx2_machine"]["md5"]


def _has_avx512() -> bool:
    """The CPU offers what torch's AVX512 kernels and oneDNN's avx512_core need."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    flags = next(
        (line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")),
        [],
    )
    return {"avx512f", "avx512bw", "avx512dq", "avx512vl"} <= set(flags)


def test_an_unknown_kernel_setting_is_refused():
    proc = subprocess.run(
        ["sh", str(REPO / "pipeline" / "python.sh"), "-c", "print('ran')"],
        env=_env(LATENTCGAN_CPU_KERNELS="avx512"),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert "LATENTCGAN_CPU_KERNELS=avx512: expected avx2 (the default) or native" in proc.stderr
