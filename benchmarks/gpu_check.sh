#!/usr/bin/env bash
# The GPU check (issue 17), one script for a CUDA machine lent for a few minutes:
#   1. a Python with the project: an existing one where `import taichi` works (the tree goes on
#      PYTHONPATH), else a venv with `pip install -e .` (offline: set PIP_FIND_LINKS to a wheel folder);
#   2. exits 3 with one line when no CUDA device can be used;
#   3. `taichi-rods bench --arch cuda` on batches of 16, 256, 4096, 16384 tails and the
#      1000-element rod (compiles the kernel for CUDA first: the later steps load it from the cache);
#   4. the sperm-collapse subset, the fast table-s3 case and the fast frequency-response case with
#      --arch cuda (benchmarks/gpu_cases.py), each in its own process under its own time limit;
#   5. compares every table with the CPU results of the same sources carried in the tree
#      (benchmarks/cpu-reference/, made by `python -m taichi_rods_benchmarks.gpu_compare cases --arch cpu
#      --out benchmarks/cpu-reference`), 1e-9 relative per column;
#   6. with the time left, the same bench on 2 CPU threads of the device, for the crossover.
# Everything goes under $OUT (default ./gpu-check-out): logs, bench JSON, cuda/ results,
# comparison.json, steps.tsv (step, exit code, seconds, limit). The whole run stays within
# --budget seconds (default 470); a step that would pass it is cut or skipped and says so.
set -u

usage() {
    cat <<EOF
usage: benchmarks/gpu_check.sh [--out DIR] [--budget SECONDS] [--subset MOTION|none] [--arch cuda|cpu] [--help]
  --out DIR        where everything is written (default: \$OUT, else ./gpu-check-out)
  --budget S       wall seconds for the whole check (default: 470)
  --subset MOTION  base motion of the sperm-collapse subset (default: the reference's), or none
  --arch cpu       rehearse every step on the CPU (default: cuda)
Exit: 0 every table agrees, 1 a table differs or a step failed, 2 bad arguments,
      3 no CUDA device, 4 the project could not be installed.
EOF
}

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OUT_DIR=${OUT:-$PWD/gpu-check-out}
BUDGET_S=470
SUBSET=""
ARCH=cuda
while [ $# -gt 0 ]; do
    case "$1" in
        --out) [ $# -ge 2 ] || { echo "gpu-check: --out needs a folder" >&2; exit 2; }; OUT_DIR=$2; shift 2 ;;
        --budget) [ $# -ge 2 ] && [[ "$2" =~ ^[0-9]+$ ]] && [ "$2" -ge 60 ] \
                      || { echo "gpu-check: --budget needs whole seconds >= 60" >&2; exit 2; }
                  BUDGET_S=$2; shift 2 ;;
        --subset) [ $# -ge 2 ] || { echo "gpu-check: --subset needs a base motion or none" >&2; exit 2; }
                  SUBSET=$2; shift 2 ;;
        --arch) [ $# -ge 2 ] && { [ "$2" = cuda ] || [ "$2" = cpu ]; } || { echo "gpu-check: --arch: cuda or cpu" >&2; exit 2; }
                ARCH=$2; shift 2 ;;
        -h|--help) usage; exit 0 ;;
        *) echo "gpu-check: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

mkdir -p "$OUT_DIR" || { echo "gpu-check: cannot create $OUT_DIR" >&2; exit 2; }
OUT_DIR=$(cd "$OUT_DIR" && pwd)
REFERENCE=$REPO/benchmarks/cpu-reference
STEPS=$OUT_DIR/steps.tsv
START=$(date +%s)
RESERVE_S=25   # kept for the comparison at the end
printf 'step\texit\tseconds\tlimit_s\n' > "$STEPS"
exec > >(tee -a "$OUT_DIR/gpu_check.log") 2>&1
echo "gpu-check: $(date -u +%FT%TZ) in $REPO, results in $OUT_DIR, budget ${BUDGET_S}s"

elapsed() { echo $(( $(date +%s) - START )); }

# step NAME LIMIT_S COMMAND...: run under the smaller of LIMIT_S and the budget left (less the
# comparison's reserve), log to NAME.log, record the outcome; 124 means cut by the time limit.
step() {
    local name=$1 limit=$2; shift 2
    local left=$(( BUDGET_S - RESERVE_S - $(elapsed) ))
    [ "$name" = compare ] && left=$(( BUDGET_S - $(elapsed) ))
    [ "$limit" -gt "$left" ] && limit=$left
    if [ "$limit" -lt 15 ]; then
        echo "gpu-check: $name skipped: out of time"
        printf '%s\tskipped\t0\t%s\n' "$name" "$limit" >> "$STEPS"
        return 125
    fi
    echo "gpu-check: $name (at most ${limit}s) ..."
    local t0 rc
    t0=$(date +%s)
    timeout -k 10 "$limit" "$@" > "$OUT_DIR/$name.log" 2>&1
    rc=$?
    printf '%s\t%s\t%s\t%s\n' "$name" "$rc" "$(( $(date +%s) - t0 ))" "$limit" >> "$STEPS"
    tail -n 25 "$OUT_DIR/$name.log"
    [ "$rc" -eq 124 ] && echo "gpu-check: $name cut at ${limit}s"
    return "$rc"
}

# 1. Python with the project
has_deps() { "$1" -c 'import taichi, numpy, scipy, pandas, click, rich' > /dev/null 2>&1; }
PY=""
for cand in "${PYTHON:-}" "$REPO/.venv/bin/python" python3.11 python3; do
    if [ -n "$cand" ] && command -v "$cand" > /dev/null 2>&1 && has_deps "$cand"; then PY=$(command -v "$cand"); break; fi
done
if [ -n "$PY" ]; then
    echo "gpu-check: using $PY (taichi importable); the tree goes on PYTHONPATH"
    export PYTHONPATH=$REPO${PYTHONPATH:+:$PYTHONPATH}
    printf 'install\treused\t0\t0\n' >> "$STEPS"
else
    VENV=${VENV:-/tmp/taichi-rods-gpu-venv}
    BASE=$(command -v python3.11 || command -v python3) || { echo "gpu-check: no python3 to install with" >&2; exit 4; }
    # --system-site-packages: whatever the machine already has (numpy, scipy, ...) need not download
    step install 200 bash -c '"$1" -m venv --system-site-packages "$2" && { "$2/bin/python" -m pip install -q -e "$3" \
        || "$2/bin/python" -m pip install -q --no-build-isolation -e "$3"; }' install "$BASE" "$VENV" "$REPO"
    PY=$VENV/bin/python
    has_deps "$PY" || { echo "gpu-check: the project could not be installed (see $OUT_DIR/install.log)" >&2; exit 4; }
fi
cd "$REPO" || exit 2
"$PY" -c 'import taichi_rods' || { echo "gpu-check: taichi_rods does not import with $PY" >&2; exit 4; }

"$PY" -m taichi_rods_benchmarks.gpu_compare reference-status --reference "$REFERENCE" \
    || echo "gpu-check: the comparison below is against a stale reference"

# 2. a CUDA device, or stop here
DEVICE=$( (nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | head -n 1) 2> /dev/null || true)
echo "gpu-check: device: ${DEVICE:-unknown (no nvidia-smi)}"
echo "${DEVICE:-unknown}" > "$OUT_DIR/device.txt"
if [ "$ARCH" = cuda ] && ! "$PY" -m taichi_rods_benchmarks.gpu_compare require-cuda > "$OUT_DIR/require-cuda.log" 2>&1; then
    grep -h "gpu-check:" "$OUT_DIR/require-cuda.log" >&2 || tail -n 3 "$OUT_DIR/require-cuda.log" >&2
    echo "gpu-check: no CUDA device: nothing was measured" >&2
    printf 'require-cuda\t3\t0\t0\n' >> "$STEPS"
    exit 3
fi
[ "$ARCH" = cuda ] && printf 'require-cuda\t0\t0\t0\n' >> "$STEPS"

# 3. throughput on the GPU
SIZES=(--batch 16 --batch 256 --batch 4096 --batch 16384 --rod-elements 1000)
step "bench-$ARCH" 200 "$PY" -m taichi_rods.cli bench --arch "$ARCH" --threads 1 "${SIZES[@]}" --ours-only \
    --out "$OUT_DIR/bench-$ARCH.json"

# 4. the compared cases on the GPU
if [ -z "$SUBSET" ]; then
    SUBSET=$("$PY" -c 'import json, sys; m = json.load(open(sys.argv[1])); print(m.get("subset_motion") or "none")' \
                 "$REFERENCE/manifest.json" 2> /dev/null || echo none)
fi
CASES=("$PY" -m taichi_rods_benchmarks.gpu_compare cases --arch "$ARCH" --out "$OUT_DIR/$ARCH" --device "${DEVICE:-unknown}")
# smallest first: on the GPU every system of these small batches is one thread, so how long they
# take there is not known; what one leaves of its limit goes to the next
step sperm-subset 120 "${CASES[@]}" --no-cases --subset "$SUBSET"
step table-s3 150 "${CASES[@]}" --case table-s3 --subset none
step frequency-response 400 "${CASES[@]}" --case frequency-response --subset none

# 5. every table against the CPU reference
step compare 25 "$PY" -m taichi_rods_benchmarks.gpu_compare compare --reference "$REFERENCE" --results "$OUT_DIR/$ARCH" \
    --out "$OUT_DIR/comparison.json"
COMPARED=$?

# 6. the same sizes on 2 CPU threads of this machine, with what time is left
RESERVE_S=0
[ "$ARCH" = cuda ] && step bench-cpu2 120 "$PY" -m taichi_rods.cli bench --arch cpu --threads 2 "${SIZES[@]}" --ours-only \
    --out "$OUT_DIR/bench-cpu2.json"

echo "gpu-check: done in $(elapsed)s; steps:"
column -t -s $'\t' "$STEPS" 2> /dev/null || cat "$STEPS"
FAILED=$(awk -F'\t' 'NR > 1 && $2 != "0" && $2 != "reused" && $1 != "bench-cpu2" {print $1}' "$STEPS" | tr '\n' ' ')
if [ "$COMPARED" -eq 0 ] && [ -z "$FAILED" ]; then
    echo "gpu-check: every table agrees with the CPU within 1e-9"
    exit 0
fi
echo "gpu-check: not clean: comparison exit $COMPARED; steps not done or failed: ${FAILED:-none}"
exit 1
