#!/usr/bin/env bash
# One GPU session's measurements (run on the device machine with Warp on PYTHONPATH; full
# outputs under $OUT, the short tables printed last):
#   collisions: the scripted scenes, the demo board and 1,000 separated fliers, with and without
#   SimConfig(collisions=True): cost and penetrations (benchmarks/collisions.py).
#   crossover (SECTIONS=crossover): the tiled and unrolled kernels between 1k and 30k fliers.
#   designs (SECTIONS=designs): every design on the scene (wind, four grabs), 1k to 1M
#   fliers at the seed's quality and 1k and 100k at the default one, and their agreement with the
#   generic kernel on this card.
set -u
OUT=${OUT:-benchmarks/results}
SECTIONS=${SECTIONS:-collisions}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
if [[ $SECTIONS == *collisions* ]]; then
    timeout 480 python3 benchmarks/collisions.py --device cuda:0 --frames 120 --separated 1000 \
        --json "$OUT/collisions_gpu.json" > "$OUT/collisions_gpu.log" 2>&1
    echo "collisions rc $?"
    tail -10 "$OUT/collisions_gpu.log"
fi
if [[ $SECTIONS == *crossover* ]]; then
    timeout 250 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
        --design-sizes 1000,3000,10000,30000 --out "$OUT" > "$OUT/crossover.log" 2>&1
    echo "crossover rc $?"
    tail -25 "$OUT/crossover.log"
fi
if [[ $SECTIONS == *designs* ]]; then
    timeout 560 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs,agree \
        --design-sizes 1000,10000,100000,1000000 --design-quality seed,default --default-sizes 1000,100000 \
        --out "$OUT" > "$OUT/designs.log" 2>&1
    echo "designs rc $?"
    tail -32 "$OUT/designs.log"
fi
