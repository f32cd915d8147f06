#!/bin/sh
# The interpreter of every DVC stage (dvc.yaml: `sh pipeline/python.sh pipeline/<stage>.py ...`):
# the project's own, whichever way dvc was started (`.venv/bin/dvc repro`, `dvc repro` in an
# activated venv, `make repro`), with this copy's own src/ first on PYTHONPATH (DVC experiments
# and `make repro PROFILE=...` run in copies of the repository and must run their own code).
#
# Which interpreter: $LATENTCGAN_PYTHON if set; else the nearest .venv/bin/python in this
# repository or a folder above it (a DVC experiment's temporary copy sits in .dvc/tmp/exps/ of
# the checkout, a profile's workspace in .profiles/<name>/); else `python` (then `python3`) on
# PATH, e.g. a copy outside the checkout run with the venv on PATH.
root=$(cd "$(dirname "$0")/.." && pwd) || exit 1
py=${LATENTCGAN_PYTHON:-}
if [ -z "$py" ]; then
    dir=$root
    while :; do
        if [ -x "$dir/.venv/bin/python" ]; then
            py=$dir/.venv/bin/python
            break
        fi
        [ "$dir" = / ] && break
        dir=$(dirname "$dir")
    done
fi
if [ -z "$py" ]; then
    py=$(command -v python || command -v python3) || {
        echo "error: pipeline/python.sh: no .venv/bin/python in $root or above it and no" \
            "python on PATH; run \`make install\` or set LATENTCGAN_PYTHON" >&2
        exit 127
    }
fi
# The CPU kernels torch uses are pinned (issue 25, item 7; reports/cpu_determinism.md): ATen's
# vectorised kernels, MKL (conditional numerical reproducibility) and oneDNN (the depth-image
# convolutions) otherwise pick their code by what the CPU offers, and a training on an AVX-512 CPU
# gives other bytes than on an AVX2 one. Pinned at AVX2 (every x86-64 server of this kind has it;
# no measurable cost in steps/s here), a stage gives the same bytes on either. The stages whose
# outputs depend on it list this file among their deps. LATENTCGAN_CPU_KERNELS=native leaves the
# libraries to choose (other bytes than the committed ones on some CPUs).
case ${LATENTCGAN_CPU_KERNELS:-avx2} in
    avx2)
        ATEN_CPU_CAPABILITY=avx2
        MKL_CBWR=AVX2,STRICT
        ONEDNN_MAX_CPU_ISA=AVX2
        export ATEN_CPU_CAPABILITY MKL_CBWR ONEDNN_MAX_CPU_ISA
        ;;
    native) ;;
    *)
        echo "error: pipeline/python.sh: LATENTCGAN_CPU_KERNELS=$LATENTCGAN_CPU_KERNELS:" \
            "expected avx2 (the default) or native" >&2
        exit 2
        ;;
esac
PYTHONPATH=$root/src exec "$py" "$@"
