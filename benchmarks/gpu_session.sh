#!/usr/bin/env bash
# One GPU session's measurements (run on the device machine with Warp on PYTHONPATH; full
# outputs under $OUT, the short tables printed last):
#   collisions: the scripted scenes, the demo board and 1,000 separated fliers, with and without
#   SimConfig(collisions=True): cost and penetrations (benchmarks/collisions.py).
#   crossover (SECTIONS=crossover): the tiled and unrolled kernels between 1k and 30k fliers, in wind.
#   designs-small, designs-large (SECTIONS=designs-small,designs-large, two calls on one warm
#   machine): every design (generic, unrolled and its through-memory variant, tiled, split) on
#   the scene (wind, four grabs) at 1k and 10k fliers, then 100k and 1M, at the seed's
#   quality and the default one, and their agreement with the generic kernel on this card.
#   profile (SECTIONS=profile): each kernel's GPU time in a frame of the unrolled and tiled designs
#   at 1k and 10k fliers (benchmarks/frame_profile.py).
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
        --design-sizes 1000,3000,10000,30000 --design-quality default --design-kernels unrolled,tiled \
        --out "$OUT" > "$OUT/crossover.log" 2>&1
    echo "crossover rc $?"
    tail -25 "$OUT/crossover.log"
fi
if [[ $SECTIONS == *designs-small* ]]; then  # about 3 minutes, compiles included
    timeout 560 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs,agree \
        --design-sizes 1000,10000 --design-quality seed,default \
        --out "$OUT/small" > "$OUT/designs_small.log" 2>&1
    echo "designs-small rc $?"
    tail -24 "$OUT/designs_small.log"
fi
if [[ $SECTIONS == *designs-large* ]]; then  # about 5 minutes on a warm machine (kernels compiled)
    timeout 560 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs \
        --design-sizes 100000,1000000 --design-quality seed,default --default-sizes 100000 \
        --out "$OUT/large" > "$OUT/designs_large.log" 2>&1
    echo "designs-large rc $?"
    tail -20 "$OUT/designs_large.log"
fi
if [[ $SECTIONS == *profile* ]]; then  # about a minute on a warm machine
    timeout 300 python3 benchmarks/frame_profile.py --device cuda:0 --sizes 1000,10000 --kernels unrolled,tiled \
        --json "$OUT/frame_profile.json" > "$OUT/frame_profile.log" 2>&1
    echo "profile rc $?"
    tail -16 "$OUT/frame_profile.log"
fi
