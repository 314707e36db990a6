#!/usr/bin/env bash
# pip install's output, read on stdin, as one progress line per package ("package 12 of 59:
# mujoco==3.3.7") instead of silence (-q) or pip's screenful; pip's errors and warnings, and the
# lines that follow an error, pass through to stderr. On a terminal the count redraws one line.
# Usage: pip install ... 2>&1 | bash scripts/pip_progress.sh TOTAL   (with set -o pipefail: pip's status)
total="${1:-?}"
n=0
failing=0
tty=0; [ -t 1 ] && tty=1
newline() { if [ "$tty" = 1 ] && [ "$n" -gt 0 ]; then printf '\n'; fi; }
while IFS= read -r line; do
  case "$line" in
    "Collecting "*|"Requirement already satisfied: "*)
      n=$((n + 1))
      name="${line#Collecting }"; name="${name#Requirement already satisfied: }"; name="${name%% *}"
      if [ "$tty" = 1 ]; then printf '\r\033[K  package %d of %s: %s' "$n" "$total" "$name"
      else printf '  package %d of %s: %s\n' "$n" "$total" "$name"; fi ;;
    "Installing collected packages:"*)
      newline; n=0; echo "  unpacking them into .venv ..." ;;
    ERROR:*|error:*|WARNING:*)
      newline; n=0; failing=1; echo "$line" >&2 ;;
    *)
      if [ "$failing" = 1 ]; then echo "$line" >&2; fi ;;
  esac
done
newline
