#!/usr/bin/env bash
# Regenerates the "## Every key" part of docs/study-files.md from the --help output of each study
# subcommand (the key tables are the single source). Usage: bash scripts/update-study-reference.sh
set -euo pipefail
cd "$(dirname "$0")/.."
flgrip=build/flgrip
[ -x "$flgrip" ] || { echo "build flgrip first (bash scripts/quickstart.sh build)" >&2; exit 1; }
doc=docs/study-files.md
head_part=$(sed '/^## Every key$/,$d' "$doc")
{
  printf '%s\n\n## Every key\n' "$head_part"
  for command in simulate identify robustness tune study; do
    printf '\nThe output of `flgrip %s --help`:\n\n```\n' "$command"
    "$flgrip" "$command" --help
    printf '```\n'
  done
} > "$doc.new"
mv "$doc.new" "$doc"
