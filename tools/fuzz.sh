#!/usr/bin/env bash
# tools/fuzz.sh [SECONDS] [TARGET...]: a short fuzz of every reader (not part of CI).
#
# Builds the libFuzzer targets (tests/fuzz/fuzz_*.c) with clang, AddressSanitizer and UBSan in
# build-fuzz/, seeds each from the shared test data (../shared/data) and small files written
# here, then runs each target for SECONDS (default 60) of wall time. Findings are written to
# build-fuzz/artifacts/ (crash-*, leak-*, oom-*) and the script exits non-zero; the corpora
# grown by the runs stay in build-fuzz/corpus/ for the next run.
# Needs: clang, libclang-rt-14-dev (libFuzzer), libomp-dev. Example: tools/fuzz.sh 30 las pcd
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(las pcd ply xyz pose octomap mesh dem tvt)
data=${TV_DATA_DIR:-../shared/data}

CC=clang CXX=clang++ cmake -S . -B build-fuzz -DTV_FUZZ=ON -DTV_WERROR=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build-fuzz -j "$(nproc)" --target "${targets[@]/#/fuzz_}"

# seeds: the real files where there are some, small hand-made ones for the rest
seeds=build-fuzz/seeds
rm -rf "$seeds"
for t in "${targets[@]}"; do mkdir -p "$seeds/$t" "build-fuzz/corpus/$t"; done
cp_if() { [ -f "$1" ] && [ -d "$seeds/$2" ] && cp "$1" "$seeds/$2/" || true; }
cp_if "$data/scans/test1_4.las" las
cp_if "$data/scans/samp11-utm-ground.pcd" pcd
cp_if "$data/scans/simple_binary.ply" ply
cp_if "$data/scans/geb079.bt" octomap
cp_if "$data/dem/marsyard2022_terrain_hm.tif" dem
if [ -d "$seeds/xyz" ]; then
  printf '# x y z\n1 2 3\n4,5,6,7\nnan 1 2\n' >"$seeds/xyz/a.xyz"
  printf 'X;Y;Z\n1;2;3\n' >"$seeds/xyz/b.csv"
fi
if [ -d "$seeds/pcd" ]; then
  printf 'VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n' \
    >"$seeds/pcd/a.pcd"
fi
if [ -d "$seeds/ply" ]; then
  printf 'ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n' \
    >"$seeds/ply/a.ply"
fi
[ -d "$seeds/pose" ] && printf '1 0 0 1\n0 1 0 2\n0 0 1 3\n0 0 0 1\n' >"$seeds/pose/a.pose"
if [ -d "$seeds/mesh" ]; then
  # the first byte picks the format: 0 OBJ, 1 STL, 2 PLY, 3 OFF
  { printf '\000'; printf 'o rock_1\nv 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n'; } >"$seeds/mesh/a.obj"
  { printf '\001'; printf 'solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n'; } \
    >"$seeds/mesh/b.stl"
fi
if [ -d "$seeds/tvt" ] && [ -x build/tools/terravol ] && [ -f "$data/scans/simple_binary.ply" ]; then
  build/tools/terravol import "$data/scans/simple_binary.ply" -o "$seeds/tvt/a.tvt" --cell 0.5 >/dev/null
fi

mkdir -p build-fuzz/artifacts
status=0
for t in "${targets[@]}"; do
  echo "== fuzz_$t for ${secs} s"
  # assimp's STL importer leaks on some malformed files (its own code): suppressed
  if ! ASAN_OPTIONS=detect_leaks=1 LSAN_OPTIONS=suppressions=tests/lsan.supp build-fuzz/tests/fuzz/fuzz_$t -max_total_time="$secs" -max_len=65536 \
      -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 -artifact_prefix=build-fuzz/artifacts/"$t"- \
      "build-fuzz/corpus/$t" "$seeds/$t" 2>"build-fuzz/fuzz_$t.log"; then
    echo "   finding: see build-fuzz/fuzz_$t.log and build-fuzz/artifacts/$t-*"
    status=1
  fi
  grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "build-fuzz/fuzz_$t.log" | sed 's/^/   /' || true
done
exit $status
