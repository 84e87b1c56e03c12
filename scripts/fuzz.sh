#!/usr/bin/env bash
# scripts/fuzz.sh [SECONDS]: builds every libFuzzer target (CMake preset fuzz: clang, ASan + UBSan)
# and runs each for SECONDS (default 20) from its committed seed corpus (tests/fuzz/corpus/<name>),
# printing one line per target: "fuzz TARGET: N runs, 0 crashes". New inputs go to a scratch copy
# of the corpus, never into the repository. A crash stops with its reproducer: fix it, add the input
# to the corpus as a regression case.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-20}
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j "$(nproc)" --target fuzz_all >/dev/null
bin=build/fuzz/tests/fuzz
work=build/fuzz/work
status=0
for corpus in tests/fuzz/corpus/*/; do
  name=$(basename "$corpus")
  exe="$bin/fuzz_$name"
  [ -x "$exe" ] || { echo "fuzz $name: target not built"; status=1; continue; }
  rm -rf "$work/$name" && mkdir -p "$work/$name/corpus" "$work/$name/artifacts"
  cp "$corpus"/* "$work/$name/corpus/"
  log="$work/$name/log.txt"
  rc=0
  "$exe" -max_total_time="$secs" -max_len=65536 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$work/$name/artifacts/" "$work/$name/corpus" >"$log" 2>&1 || rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -1)
  crashes=$(find "$work/$name/artifacts" -type f | wc -l)
  echo "fuzz $name: ${runs:-0} runs, $crashes crashes"
  if [ "$rc" != 0 ] || [ "$crashes" != 0 ]; then
    status=1
    grep -E "ERROR|SUMMARY|runtime error|Test unit written" "$log" | head -8 >&2
  fi
done
exit $status
