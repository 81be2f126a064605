#!/bin/bash
# How much the ringdetect benchmark's arm-scene figures depend on the RANSAC draws: part A of
# bench_ringdetect (30 camera poses at 40-80 mm x 3 frames) with the detector's own seed (0) and
# four other seeds (the detector's defaults, track-edges on); with --no-track-edges also with
# track-edges off. Usage:
#   tests/ring/bench_seed_spread.sh build/tests/ring/bench_ringdetect [--no-track-edges]
set -e
bench=${1:-build/tests/ring/bench_ringdetect}
modes=("")
[ "$2" = "--no-track-edges" ] && modes+=("full")
for mode in "${modes[@]}"; do
  echo
  echo "ringdetect arm scenes by RANSAC seed${mode:+, track-edges off} (0: the detector's default seed):"
  echo
  echo "| seed | 3-D centre RMS 40-80 mm (mm) | worst 40-80 mm (mm) | normal RMS (deg) | half arcs RMS (px) | half arcs 40-80 mm (px) | detected >= 40 % visible | without a pose | wrong numbers | unmatched detections |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  for seed in 0 101 202 303 404; do
    args=(--arm-only)
    [ "$seed" != 0 ] && args+=(--seed "$seed")
    if [ -n "$mode" ]; then
      RING_NO_TRACK_EDGES=1 "$bench" "${args[@]}" | tail -1
    else
      "$bench" "${args[@]}" | tail -1
    fi
  done
done
