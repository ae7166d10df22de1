#!/usr/bin/env bash
# Runs a command and prints, on stderr at the end, the peaks of its anonymous memory (RssAnon:
# what the process itself allocated) and its file-backed memory (RssFile: mapped files, which the
# kernel may drop), sampled every 0.1 s from /proc/PID/status. Peak RSS (GNU time's %M) counts
# both; a streaming `fluxcal apply` is bounded in the first.
#
#     bash benches/peak_anon.sh fluxcal apply CAL.json --session SURVEY.ron --out OUT.parquet
set -u
"$@" &
pid=$!
max_anon=0
max_file=0
while kill -0 "$pid" 2>/dev/null; do
    if read -r anon file < <(awk '/^RssAnon/{a=$2} /^RssFile/{f=$2} END{print a+0, f+0}' "/proc/$pid/status" 2>/dev/null); then
        [ "$anon" -gt "$max_anon" ] && max_anon=$anon
        [ "$file" -gt "$max_file" ] && max_file=$file
    fi
    sleep 0.1
done
wait "$pid"
status=$?
echo "peak RssAnon ${max_anon} kB, peak RssFile ${max_file} kB" >&2
exit "$status"
