#!/usr/bin/env bash
# One GPU session's measurements (run on the device machine with Warp on PYTHONPATH):
#   1. collisions on cuda:0 - the scripted scenes, the demo board and separated fliers, with and
#      without SimConfig(collisions=True): cost and penetrations (benchmarks/collisions.py);
#   2. the tiled and unrolled kernels between 1k and 30k fliers (the crossover of issue 5).
# Full outputs go under $OUT; the short tables are printed last.
set -u
OUT=${OUT:-benchmarks/results}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
timeout 300 python3 benchmarks/collisions.py --device cuda:0 --frames 120 --separated 1000 \
    --json "$OUT/collisions_gpu.json" > "$OUT/collisions_gpu.log" 2>&1
echo "collisions rc $?"
timeout 250 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
    --design-sizes 1000,3000,10000,30000 --out "$OUT" > "$OUT/crossover.log" 2>&1
echo "crossover rc $?"
tail -12 "$OUT/collisions_gpu.log"
tail -25 "$OUT/crossover.log"
