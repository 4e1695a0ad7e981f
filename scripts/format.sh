#!/usr/bin/env bash
# Formats every tracked C++ source with the repo's .clang-format; --check only reports.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.h' '*.cc' | grep -v '^tests/support/proto/')
if [ "${1:-}" = "--check" ]; then
  clang-format --dry-run -Werror "${files[@]}"
  echo "format: ok"
else
  clang-format -i "${files[@]}"
fi
