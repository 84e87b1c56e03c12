#!/usr/bin/env bash
# scripts/fuzz.sh [SECONDS]: builds the AgileX decoder fuzz target with clang's libFuzzer (+ASan,
# UBSan) and runs it for SECONDS (default 60) from a seed corpus of valid frames.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
out=build/fuzz
mkdir -p "$out/corpus"
clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -Idrivers/include -Ihal/include \
  tests/fuzz/fuzz_agilex_decode.cpp drivers/src/agilex_v2.cpp drivers/src/agilex_base.cpp \
  -o "$out/fuzz_agilex_decode"
# Seeds: one valid frame of each kind (id_hi id_lo flags dlc data...).
seed() { printf "$2" >"$out/corpus/$1"; }
seed motion '\x01\x11\x00\x08\x00\x96\x00\x32\x00\x00\x00\x00'
seed system '\x02\x11\x00\x08\x00\x01\x00\xfc\x00\x00\x00\x07'
seed mstate '\x02\x21\x00\x08\x01\xf4\xfe\x0c\x00\x00\x00\x00'
seed odom   '\x03\x11\x00\x08\x00\x01\x86\xa0\xff\xff\xfc\x18'
seed mode   '\x04\x21\x00\x01\x01\x00\x00\x00\x00\x00\x00\x00'
seed text   '\x04\xa1\x00\x08SCOUT V2'
"$out/fuzz_agilex_decode" -max_total_time="$secs" -max_len=240 -print_final_stats=1 "$out/corpus" 2>&1 | tail -15
