#!/usr/bin/env bash
# clang-tidy 14 with the repository's .clang-tidy on the .cc files changed against a base (the
# merge base with origin/main where there is one, else HEAD~1; uncommitted and new files count),
# or on every .cc file with --all. Any finding fails. It reads the compile commands of
# build/clang (cmake --preset clang; generated proto headers must be built, scripts/test.sh
# does) or else build/ci.
#   scripts/clang-tidy.sh [--all | --base REV] [-p BUILD_DIR] [FILE.cc ...]
set -euo pipefail
cd "$(dirname "$0")/.."

all=0
base=""
build_dir=""
files=()
while [ $# -gt 0 ]; do
  case "$1" in
    --all) all=1 ;;
    --base) base="$2"; shift ;;
    -p) build_dir="$2"; shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    -*) echo "clang-tidy.sh: unknown option $1" >&2; exit 2 ;;
    *) files+=("$1") ;;
  esac
  shift
done

if [ -z "$build_dir" ]; then
  for dir in build/clang build/ci; do
    if [ -f "$dir/compile_commands.json" ]; then build_dir="$dir"; break; fi
  done
fi
if [ -z "$build_dir" ] || [ ! -f "$build_dir/compile_commands.json" ]; then
  echo "clang-tidy.sh: no compile_commands.json (run cmake --preset clang first)" >&2
  exit 2
fi

if [ ${#files[@]} -eq 0 ]; then
  if [ $all -eq 1 ]; then
    mapfile -t files < <(git ls-files '*.cc')
  else
    if [ -z "$base" ]; then
      # On main itself (or without origin/main) the change is the last commit. A shallow clone
      # without the parent has no change to compare: the tree's findings are fixed as files are
      # touched, so it checks nothing rather than every file (--all does that).
      base=$(git merge-base HEAD origin/main 2>/dev/null || true)
      if [ -z "$base" ] || [ "$base" = "$(git rev-parse HEAD)" ]; then
        base=$(git rev-parse -q --verify 'HEAD~1^{commit}' || true)
      fi
      if [ -z "$base" ]; then
        echo "clang-tidy: no parent commit to compare with (shallow clone): nothing to check"
        exit 0
      fi
    fi
    echo "clang-tidy: .cc files changed since $(git rev-parse --short "$base")"
    mapfile -t files < <({ git diff --name-only --diff-filter=d "$base" -- '*.cc'
                           git ls-files --others --exclude-standard -- '*.cc'; } | sort -u)
  fi
fi

# Only files the build compiles: clang-tidy would guess the flags of any other and fail on them.
mapfile -t files < <(/usr/bin/python3 - "$build_dir/compile_commands.json" "${files[@]}" <<'EOF'
import json, os, sys
compiled = {os.path.realpath(entry["file"]) for entry in json.load(open(sys.argv[1]))}
for name in sys.argv[2:]:
    if os.path.realpath(name) in compiled:
        print(name)
EOF
)
if [ ${#files[@]} -eq 0 ]; then
  echo "clang-tidy: no compiled .cc file to check"
  exit 0
fi

# Headers of ours only, anchored at this checkout: "src/" alone also matches torch/csrc/, and
# build/*/tests/ holds generated code.
header_filter="^$PWD/(src|server|client|tests|bench|tools|fuzz)/"
echo "clang-tidy: ${#files[@]} file(s), compile commands of $build_dir"
status=0
# Without clang's "N warnings generated." per file (those are third-party, not shown).
printf '%s\0' "${files[@]}" |
  xargs -0 -n 1 -P "$(nproc)" clang-tidy-14 --quiet -p "$build_dir" \
    --header-filter="$header_filter" --warnings-as-errors='*' 2>&1 |
  { grep -Ev '^[0-9]+ warnings?( and [0-9]+ errors?)? generated\.$' || true; } || status=$?
if [ $status -ne 0 ]; then
  echo "clang-tidy: findings above (fix them, or disable a check in .clang-tidy saying why)"
  exit 1
fi
echo "clang-tidy: ok"
