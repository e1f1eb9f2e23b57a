#!/usr/bin/env bash
# tools/fuzz_serve.sh [SECONDS]: a short fuzz of the server's request handling (not part of CI).
#
# Builds the libFuzzer target tests/fuzz/fuzz_serve_request.c with clang, AddressSanitizer and
# UBSan in build-fuzz-serve/, seeds it with small valid requests (the first byte of an input
# picks the route: 0 contact, 1 terrains, 2 wheels, 3 sessions, 4 jobs, 5 height window, ...),
# and runs it for SECONDS (default 60) of wall time. Findings (crash-*, leak-*, oom-*, timeout-*)
# go to build-fuzz-serve/artifacts/ and the script exits non-zero; the corpus grown by a run
# stays in build-fuzz-serve/corpus/ for the next one.
# Needs: clang, libclang-rt-14-dev (libFuzzer), libomp-dev. Example: tools/fuzz_serve.sh 30
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
out=build-fuzz-serve

CC=clang CXX=clang++ cmake -S . -B "$out" -DTV_FUZZ=ON -DTV_WERROR=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$out" -j "$(nproc)" --target fuzz_serve_request

seeds=$out/seeds
rm -rf "$seeds"
mkdir -p "$seeds" "$out/corpus" "$out/artifacts"
seed() { printf "$1" >"$seeds/$2"; }
seed '\000{"terrain":"t","states":[{"wheel":"w","pose":{"pos":[0,0,0.11],"quat":[1,0,0,0]},"vel":[0.1,0,0],"spin":1}]}' contact
seed '\000{"terrain":"t","soil":[{"base":"dry_sand","c_kPa":2},"snow"],"force":{"model":"distributed","cv":0.2},"exponent":1.1,"states":[{"wheel":"o","pose":{"pos":[0.1,0,0.12],"euler":[0.1,0.2,0.3]},"omega":[0,1,0]}]}' contact2
seed '\001{"kind":"rough","size":[0.5,0.5],"cell":0.01,"rms":0.01,"octaves":3,"seed":9}' terrain
seed '\001{"kind":"file","file":"../x.tvt"}' terrain_file
seed '\002{"kind":"torus","outer":0.2,"tube":0.05}' wheel
seed '\003{"terrain":"t","soil":"lunar_nominal","idle_timeout":3}' session
seed '\004{"kind":"wheel","params":{"wheel":"w","slips":[0,"static"]}}' job
seed '\005i0ni0j0nj' window

echo "== fuzz_serve_request for ${secs} s"
status=0
if ! ASAN_OPTIONS=detect_leaks=1 "$out/tests/fuzz_serve_request" -max_total_time="$secs" -max_len=8192 \
    -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 -artifact_prefix="$out/artifacts/" \
    "$out/corpus" "$seeds" 2>"$out/fuzz_serve_request.log"; then
  echo "   finding: see $out/fuzz_serve_request.log and $out/artifacts/"
  status=1
fi
grep -E "stat::number_of_executed_units|stat::peak_rss_mb|cov:" "$out/fuzz_serve_request.log" | tail -3 | sed 's/^/   /' || true
exit $status
