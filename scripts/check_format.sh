#!/usr/bin/env bash
# check_format.sh SRC: every C++ source of the project's folders is as .clang-format lays it out
# (clang-format --dry-run -Werror); names the files that are not. `clang-format -i FILE` fixes one.
set -uo pipefail
cd "$1" || exit 1
mapfile -t files < <(find hal control fusion drivers firmware tools tests toolchain \
  \( -name '*.cpp' -o -name '*.hpp' -o -name '*.inc' -o -name '*.h' \) -type f 2>/dev/null | sort)
[ "${#files[@]}" -gt 0 ] || { echo "no sources found under $1"; exit 1; }
out=$(clang-format --dry-run -Werror "${files[@]}" 2>&1)
rc=$?
if [ $rc -ne 0 ]; then
  echo "not clang-formatted (or clang-format failed, rc $rc):"
  printf '%s\n' "$out" | grep -oE '^[^:]+:[0-9]+:[0-9]+: (error|warning)' | cut -d: -f1 | sort -u
  printf '%s\n' "$out" | grep -vE '^[^:]+:[0-9]+:[0-9]+: ' | grep -vE '^\s' | head -5
  exit 1
fi
echo "clang-format: ${#files[@]} files formatted"
