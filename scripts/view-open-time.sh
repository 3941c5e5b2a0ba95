#!/usr/bin/env bash
# view-open-time.sh PAGE [RUNS]: how long a `softkin view` page takes to open in headless
# Chromium, networking disabled, a fresh profile each run: the page's own time from the start
# of loading to the drawn plot (`data-ready-ms` of #softkin-status, docs/formats.md) and the
# browser process's wall time (start-up and shut-down included). Needs Debian's chromium.
set -eu
page=$(realpath "$1"); runs=${2:-3}
for i in $(seq "$runs"); do
  profile=$(mktemp -d)
  start=$(date +%s%N)
  dom=$(timeout -s KILL 120 chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader \
    --disable-quic --no-first-run --disable-background-networking --disable-component-update \
    --disable-sync --proxy-server=127.0.0.1:9 "--host-resolver-rules=MAP * ~NOTFOUND" \
    --user-data-dir="$profile" --window-size=1200,900 --dump-dom "file://$page" 2>/dev/null)
  end=$(date +%s%N)
  rm -rf "$profile"
  ready=$(grep -o 'data-ready-ms="[0-9]*"' <<<"$dom" | grep -o '[0-9]\+' || true)
  errors=$(grep -o 'data-errors="[0-9]*"' <<<"$dom" | grep -o '[0-9]\+' || true)
  echo "run $i: plot drawn ${ready:-(not drawn)} ms after the page started loading; script errors ${errors:-?}; chromium ran $(( (end - start) / 1000000 )) ms"
done
