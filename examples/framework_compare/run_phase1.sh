#!/bin/bash
cd "$(dirname "$0")"
B=./burn/target/release/nn_burn
C=./candle/target/release/nn_candle
log() { echo "=== $* | loadavg $(cat /proc/loadavg) | $(date +%T)"; }
log flex train a run1; BACKEND=flex $B train 12 4 128 5 2 2>&1
log flex train a run2; BACKEND=flex $B train 12 4 128 5 2 2>&1
log candle train a run2; $C train 12 4 128 5 2 2>&1
log candle infer; $C infer 5 2>&1
log flex infer; BACKEND=flex $B infer 5 2>&1
log candle train a RAYON_NUM_THREADS=1; RAYON_NUM_THREADS=1 $C train 12 4 128 3 1 2>&1
log flex train a RAYON_NUM_THREADS=1; RAYON_NUM_THREADS=1 BACKEND=flex $B train 12 4 128 3 1 2>&1
log end
