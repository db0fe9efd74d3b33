#!/bin/bash
cd "$(dirname "$0")"
N=./burn/target_nd/release/nn_burn
B=./burn/target/release/nn_burn
C=./candle/target/release/nn_candle
log() { echo "=== $* | loadavg $(cat /proc/loadavg) | $(date +%T)"; }
log flex train a rerun; BACKEND=flex $B train 12 4 128 5 2 2>&1
log candle train a rerun; $C train 12 4 128 5 2 2>&1
log flex infer rerun; BACKEND=flex $B infer 5 2>&1 | grep -E "median|reload"
log candle infer rerun; $C infer 5 2>&1 | grep -E "median|reload"
log flex train a RAYON_NUM_THREADS=1; RAYON_NUM_THREADS=1 BACKEND=flex $B train 12 4 128 3 1 2>&1 | tail -1
log candle train a RAYON_NUM_THREADS=1; RAYON_NUM_THREADS=1 $C train 12 4 128 3 1 2>&1 | tail -1
log candle train b; $C train 24 8 256 5 2 2>&1
log flex train b; BACKEND=flex $B train 24 8 256 5 2 2>&1
log ndarray train b; BACKEND=ndarray $N train 24 8 256 3 2 2>&1
log end
