#!/usr/bin/env bash
# scripts/gen-config-doc.sh [MSVS] [OUT]: docs/config-reference.md from the schema itself: every key of
# `msvs run --config` with its doc line, unit, range, default and whether `param set` may change it
# live (`--check-config` on an empty file prints the defaults). ctest config_reference_current fails
# when the committed file is stale.
set -euo pipefail
cd "$(dirname "$0")/.."
msvs=${1:-build/release/firmware/msvs}
out=${2:-docs/config-reference.md}
empty=$(mktemp)
trap 'rm -f "$empty"' EXIT
{
  echo "# Configuration reference (\`msvs run --config FILE\`)"
  echo
  echo "Every key with its default, as \`msvs run --config FILE --check-config\` prints a resolved file (made by"
  echo "\`bash scripts/gen-config-doc.sh\` from the schema in \`firmware/config/config.cpp\`). Each comment line reads: what"
  echo "the key does; unit; range or choices; \`live\` when \`param set\` on the console may change it while"
  echo "running. A missing key keeps its default; an unknown key, a wrong type or a value out of range stops"
  echo "start-up naming the file, the line and the key."
  echo
  echo '```toml'
  "$msvs" run --config "$empty" --check-config 2>/dev/null
  echo '```'
} >"$out"
