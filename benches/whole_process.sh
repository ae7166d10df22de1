#!/usr/bin/env bash
# The whole-process measurements of docs/performance.md, in order. Run from the workspace root:
#
#     bash benches/whole_process.sh [DIR]          # DIR defaults to target/perf
#     SCALE=1 bash benches/whole_process.sh [DIR]  # also the scale runs of issue #12 (≈ 5 GB of
#                                                  # inputs: 16-probe sessions, a 10^7-epoch survey)
#
# Needs hyperfine (`apt-get install -y hyperfine`) and GNU time (/usr/bin/time); the scipy
# comparison runs only if numpy and scipy import. Nothing here is part of the test command.
set -euo pipefail

DIR=${1:-target/perf}
BIN=${CARGO_TARGET_DIR:-target}/release/fluxcal
mkdir -p "$DIR"

# --all-targets: the benches' dev-dependencies unify polars's features with the binary's, so this one
# release build serves both `fluxcal` and `cargo bench --profile release` (a `--bin fluxcal` build
# alone would be rebuilt with other features by the first `cargo bench`, polars included).
cargo build --release --workspace --all-targets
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

if python3 -c "import numpy, scipy, pyarrow" 2>/dev/null; then
    echo "== the numpy peer, whole process: pyarrow CSV read + scipy least_squares (lm, analytic Jacobian)"
    uptime
    for run in 1 2 3; do
        /usr/bin/time -f "peer: %e s wall, %U s user, %S s system, %M kB peak" env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
            python3 benches/scipy_compare.py "$DIR/paired-1e6.csv" --reader pyarrow --jac analytic --repeat 1 |
            grep -E "read|least_squares" || true
        /usr/bin/time -f "fluxcal fit: %e s wall, %U s user, %S s system, %M kB peak" \
            "$BIN" fit "$DIR/paired-1e6.csv" --out "$DIR/fit-1e6.json" --force >/dev/null
    done
    uptime
fi

if [ "${SCALE:-0}" = 1 ]; then
    [ -f "$DIR/lab16/session.ron" ] || cargo bench --profile release --bench fixtures -- "$DIR" --scale
    [ -f "$DIR/survey16/survey.parquet" ] || cargo bench --profile release --bench fixtures -- "$DIR" --survey16
    [ -f "$DIR/lab16csv/session.ron" ] ||
        "$BIN" simulate lab --config configs/lab-gradiometer-16.ron --out-dir "$DIR/lab16csv"
    echo "== fluxcal calibrate, 16 probes x 997 500 samples (Parquet, 309 MB; CSV, 913 MB), whole process"
    uptime
    for session in lab16 lab16csv; do
        for run in 1 2 3; do
            /usr/bin/time -f "$session: %e s wall, %U s user, %S s system, %P CPU, %M kB peak" \
                "$BIN" calibrate "$DIR/$session/session.ron" --out "$DIR/cal-$session.json" --force >/dev/null
        done
    done
    uptime
    echo "== fluxcal apply of the 16-probe session: the agreement check of every window against none"
    for run in 1 2 3; do
        for extra in "" --allow-disagreement; do
            /usr/bin/time -f "apply lab16 ${extra:-(checked)}: %e s wall, %U s user" \
                "$BIN" apply "$DIR/cal-lab16.json" --session "$DIR/lab16/session.ron" \
                --out "$DIR/apply-lab16.parquet" --force $extra >/dev/null
        done
    done
    echo "== linearity: 4, 8, 16 probes x 10^5 and 10^6 samples"
    for probes in 4 8 16; do
        for n in 1e5 1e6; do
            for run in 1 2 3; do
                /usr/bin/time -f "lab$probes-$n: %e s wall, %U s user, %S s system, %M kB peak" \
                    "$BIN" calibrate "$DIR/lab$probes-$n/session.ron" --out "$DIR/cal-lab$probes-$n.json" --force >/dev/null
            done
        done
    done
    uptime
    echo "== fluxcal apply, 16-probe Parquet survey of 10^7 epochs"
    uptime
    FIXTURES=$(ls -t "${CARGO_TARGET_DIR:-target}"/release/deps/fixtures-* | grep -v '\.d$' | head -n 1)
    /usr/bin/time -f "decode only: %e s wall, %U s user, %S s system, %P CPU, %M kB peak" \
        "$FIXTURES" "$DIR/survey16/survey.ron" --decode-only
    # The fixture's calibration has no alignment for one probe: the gradients cost the same.
    for codec in lz4 zstd; do
        /usr/bin/time -f "apply --compression $codec: %e s wall, %U s user, %S s system, %P CPU, %M kB peak" \
            bash benches/peak_anon.sh "$BIN" apply "$DIR/survey16/calibration.json" \
            --session "$DIR/survey16/survey.ron" --out "$DIR/applied16.parquet" --force \
            --allow-unaligned --compression "$codec"
        ls -l "$DIR/applied16.parquet"
    done
    rm -f "$DIR/applied16.parquet"
    uptime
fi

if python3 -c "import numpy, scipy" 2>/dev/null; then
    echo "== scipy least_squares (lm), same 10^6 samples, reading excluded"
    uptime
    for jac in 2-point analytic; do
        env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
            python3 benches/scipy_compare.py "$DIR/paired-1e6.csv" --jac "$jac" --repeat 2
        uptime
    done
fi
