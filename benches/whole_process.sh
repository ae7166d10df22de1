#!/usr/bin/env bash
# The whole-process measurements of docs/performance.md, in order. Run from the workspace root:
#
#     bash benches/whole_process.sh [DIR]          # DIR defaults to target/perf
#
# Needs hyperfine (`apt-get install -y hyperfine`) and GNU time (/usr/bin/time); the scipy
# comparison runs only if numpy and scipy import. Nothing here is part of the test command.
set -euo pipefail

DIR=${1:-target/perf}
BIN=target/release/fluxcal
mkdir -p "$DIR"

cargo build --release --bin fluxcal
# Inputs: the 10^6-row paired CSV (standard-library Python) and the lab/survey sessions.
[ -f "$DIR/paired-1e6.csv" ] || python3 benches/gen_paired.py "$DIR/paired-1e6.csv" --rows 1000000
[ -f "$DIR/paired-1e5.csv" ] || python3 benches/gen_paired.py "$DIR/paired-1e5.csv" --rows 100000
[ -f "$DIR/survey/survey.parquet" ] || cargo bench --profile release --bench fixtures -- "$DIR"

echo "== machine"
nproc
lscpu | head -n 15
rustc --version
uptime

echo "== fluxcal fit, 10^6-row CSV, whole process (two threads, then one)"
uptime
hyperfine -N --warmup 2 --runs 10 \
    "$BIN fit $DIR/paired-1e6.csv --out $DIR/fit-1e6.json --force" \
    "$BIN fit $DIR/paired-1e5.csv --out $DIR/fit-1e5.json --force"
RAYON_NUM_THREADS=1 hyperfine -N --warmup 1 --runs 5 \
    "$BIN fit $DIR/paired-1e6.csv --out $DIR/fit-1e6-t1.json --force"
cmp "$DIR/fit-1e6.json" "$DIR/fit-1e6-t1.json" && echo "one and two threads: identical calibration files"
/usr/bin/time -v "$BIN" fit "$DIR/paired-1e6.csv" --out "$DIR/fit-1e6.json" --force 2>&1 |
    grep -E "Elapsed|Maximum resident|Percent of CPU|User time|System time" || true
uptime

echo "== fluxcal calibrate, 4 probes x 35 000 samples, 50 attitudes"
uptime
hyperfine -N --warmup 1 --runs 10 \
    "$BIN calibrate $DIR/lab/session.ron --out $DIR/cal-lab.json --force" \
    "$BIN calibrate $DIR/lab/session-static.ron --out $DIR/cal-lab-static.json --force"
for s in session session-static; do
    /usr/bin/time -v "$BIN" calibrate "$DIR/lab/$s.ron" --out "$DIR/cal-$s.json" --force \
        2>&1 >/dev/null | grep -E "Elapsed|Maximum resident|Percent of CPU|User time|System time"
done

echo "== fluxcal apply, 4-probe Parquet survey of 10^6 epochs"
uptime
hyperfine -N --warmup 1 --runs 5 \
    "$BIN apply $DIR/survey/calibration.json --session $DIR/survey/survey.ron --out $DIR/applied.parquet --force" \
    "$BIN apply $DIR/survey/calibration.json --session $DIR/survey/survey.ron --out $DIR/applied.csv --force"
/usr/bin/time -v "$BIN" apply "$DIR/survey/calibration.json" --session "$DIR/survey/survey.ron" \
    --out "$DIR/applied.parquet" --force 2>&1 >/dev/null |
    grep -E "Elapsed|Maximum resident|Percent of CPU|User time|System time"

if python3 -c "import numpy, scipy" 2>/dev/null; then
    echo "== scipy least_squares (lm), same 10^6 samples, reading excluded"
    uptime
    for jac in 2-point analytic; do
        env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
            python3 benches/scipy_compare.py "$DIR/paired-1e6.csv" --jac "$jac" --repeat 2
        uptime
    done
fi
