#!/bin/bash
cd "$(dirname "$0")"
N=./burn/target_nd/release/nn_burn
B=./burn/target/release/nn_burn
C=./candle/target/release/nn_candle
log() { echo "=== $* | loadavg $(cat /proc/loadavg) | $(date +%T)"; }
log ndarray params; BACKEND=ndarray $N params 2>&1
log ndarray train a run1; BACKEND=ndarray $N train 12 4 128 5 2 2>&1
log ndarray train a run2; BACKEND=ndarray $N train 12 4 128 5 2 2>&1
log ndarray infer; BACKEND=ndarray $N infer 5 2>&1
log ndarray train a RAYON_NUM_THREADS=1; RAYON_NUM_THREADS=1 BACKEND=ndarray $N train 12 4 128 3 1 2>&1
log candle train a run1 final-init; $C train 12 4 128 5 2 2>&1
log candle train a run2 final-init; $C train 12 4 128 5 2 2>&1
log candle infer final-init; $C infer 5 2>&1
log end
