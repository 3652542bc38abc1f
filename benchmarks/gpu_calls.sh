#!/usr/bin/env bash
# One GPU machine's measurements (run on the device machine with Warp on PYTHONPATH; full
# outputs under $OUT, the short tables printed last):
#   collisions: the scripted scenes, the demo board and 1,000 separated fliers, with and without
#   SimConfig(collisions=True): cost and penetrations (benchmarks/collisions.py).
#   crossover (SECTIONS=crossover): the tiled and unrolled kernels between 10k and 50k fliers, in wind
#   at the seed's quality, where kernel="auto" switches (solver.AUTO_TILED_MAX_FLIERS).
#   textures (SECTIONS=textures): the generic and tiled kernels on 11x11 and 18x18 fliers (1024 and
#   2048 px), 1k and 100k of them, which kernel="auto" with solver="colored" runs tiled.
#   designs-small, designs-large (SECTIONS=designs-small,designs-large, two calls on one warm
#   machine): every design (generic, unrolled and its through-memory variant, tiled) on
#   the issue's scene (wind, four grabs) at 1k and 10k fliers, then 100k and 1M, at the seed's
#   quality and the default one, and their agreement with the generic kernel on this card.
#   trees (SECTIONS=trees TREES="baseline_head mid_head"): the package of each older tree (made with
#   git archive, carried along) timed by this tree's benchmark, as the baseline section does for one.
#   norestore (SECTIONS=norestore): the calm section with SimConfig(restore_strain=0), the shape
#   restore's launch left out, to time what it costs (under wind it is left out anyway).
#   calm (SECTIONS=calm): a board with no wind, then resting, then asleep (what a scene that uses
#   nothing pays), at CALM_SIZES fliers.
#   accuracy (SECTIONS=accuracy): benchmarks/accuracy.py's scenes on the card at the seed's settings
#   (errors there against the CPU's: the fast-math functions are approximate only on CUDA).
#   soft (SECTIONS=soft,quality-default): the generic, register and tiled kernels with
#   SimConfig(bending_compliance=SOFT_BEND) at the default quality, against the rigid ones.
#   carry (SECTIONS=carry): the compensated Verlet step's cost, A4 boards at 16 substeps with and
#   without it, per design, at CARRY_SIZES fliers (benchmarks/carry_cost.py).
#   profile (SECTIONS=profile): each kernel's GPU time in a frame of the unrolled and tiled designs
#   at 1k and 10k fliers (benchmarks/frame_profile.py).
#   paper (SECTIONS=paper, about 7 minutes with compiles): the paper model (the default) against the
#   seed's scheme: benchmarks/default_cost.py at 1,000 and 100,000 fliers (COST_VARIANTS: which of
#   its variants, beside the seed); every design at 512, 1024
#   and 2048 px (1,000 fliers) at both qualities, with what kernel="auto" picks; 1M fliers of 7x7 at
#   the defaults with wind and four grabs (MILLION_KERNELS: which designs). COST_LIMIT, MILLION_LIMIT or
#   PX_LIMIT=0 leaves that part out.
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
if [[ $SECTIONS == *paper* ]]; then
    [[ ${COST_LIMIT:-170} == 0 ]] || timeout ${COST_LIMIT:-170} python3 benchmarks/default_cost.py --device cuda:0 --fliers ${COST_SIZES:-1000,100000} \
        ${COST_VARIANTS:+--variants "$COST_VARIANTS"} > "$OUT/default_cost.log" 2>&1
    echo "default_cost rc $?"
    tail -12 "$OUT/default_cost.log"
    [[ ${MILLION_LIMIT:-170} == 0 ]] || timeout ${MILLION_LIMIT:-170} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
        --design-sizes 1000000 --design-quality default --design-kernels ${MILLION_KERNELS:-auto} --out "$OUT/million" > "$OUT/million.log" 2>&1
    echo "million rc $?"
    tail -3 "$OUT/million.log"
    [[ ${PX_LIMIT:-230} == 0 ]] || timeout ${PX_LIMIT:-230} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
        --design-sizes 1000 --design-quality default,seed --design-textures ${PX_TEXTURES:-512,1024,2048} \
        --design-kernels ${PX_KERNELS:-generic,unrolled,tiled,tiled-grid,auto} --out "$OUT/px" > "$OUT/px.log" 2>&1
    echo "px rc $?"
    tail -32 "$OUT/px.log"
fi
if [[ $SECTIONS == *crossover* ]]; then
    timeout 250 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
        --design-sizes 10000,20000,30000,50000 --design-quality seed --design-kernels unrolled,tiled \
        --out "$OUT/crossover" > "$OUT/crossover.log" 2>&1
    echo "crossover rc $?"
    tail -10 "$OUT/crossover.log"
fi
if [[ $SECTIONS == *textures* ]]; then  # about 2 minutes
    timeout ${TEX_LIMIT:-270} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections designs \
        --design-sizes ${TEX_SIZES:-1000,100000} --design-quality seed --design-textures 1024,2048 \
        --design-kernels ${TEX_KERNELS:-generic,tiled} \
        --out "$OUT/textures" > "$OUT/textures.log" 2>&1
    echo "textures rc $?"
    tail -14 "$OUT/textures.log"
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
if [[ $SECTIONS == *smoke* ]]; then  # 100 fliers of the tiled kernel under its own limit (a hang costs 150 s, not the call)
    timeout 150 python3 benchmarks/gpu_scale.py --device cuda:0 --frames 20 --sections designs \
        --design-sizes 100 --design-quality seed --design-kernels tiled --out "$OUT/smoke" > "$OUT/smoke.log" 2>&1
    echo "smoke rc $?"
    tail -3 "$OUT/smoke.log"
fi
run_tree() {  # NAME DIR SIZES KERNELS: the package under DIR (an older tree) timed by this tree's benchmark
    mkdir -p "$2/benchmarks" && cp benchmarks/gpu_scale.py "$2/benchmarks/"
    timeout ${BASE_LIMIT:-200} python3 "$2/benchmarks/gpu_scale.py" --device cuda:0 --frames 100 --sections designs \
        --design-sizes ${BASE_SIZES:-$3} --design-quality seed --design-kernels ${BASE_KERNELS:-$4} \
        --out "$OUT/$1" > "$OUT/$1.log" 2>&1
    echo "$1 rc $?"
    tail -6 "$OUT/$1.log"
}
if [[ $SECTIONS == *baseline* ]]; then  # the package under $BASELINE, same scene
    run_tree baseline "$BASELINE" 1000,10000,100000 tiled
fi
if [[ $SECTIONS == *trees* ]]; then  # each older tree in $TREES (space-separated dirs holding a warpboard/)
    for tree in ${TREES:-}; do
        run_tree "tree_$(basename "$tree")" "$tree" 1000,1000000 unrolled
    done
fi
if [[ $SECTIONS == *current* ]]; then  # this tree's tiled and unrolled kernels (both orders) on the same scene, and agreement
    timeout ${CUR_LIMIT:-400} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs,agree \
        --design-sizes ${CUR_SIZES:-1000,10000,100000} --design-quality seed \
        --design-kernels ${CUR_KERNELS:-unrolled,unrolled-colored,tiled} \
        --out "$OUT/current" > "$OUT/current.log" 2>&1
    echo "current rc $?"
    tail -16 "$OUT/current.log"
fi
if [[ $SECTIONS == *quality-default* ]]; then  # the default quality (3 x 4, colour order for the tiled kernel)
    timeout ${DEF_LIMIT:-200} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs \
        --design-quality default --default-sizes ${DEF_SIZES:-1000,1000000} --design-kernels ${DEF_KERNELS:-unrolled,tiled} \
        --out "$OUT/default" > "$OUT/default.log" 2>&1
    echo "quality-default rc $?"
    tail -6 "$OUT/default.log"
fi
if [[ $SECTIONS == *norestore* ]]; then  # the calm board with the shape restore left out (its cost; no wind: under wind it is out anyway)
    timeout ${NR_LIMIT:-200} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections calm \
        --sizes ${CALM_SIZES:-1000,100000} --restore-strain 0 --out "$OUT/norestore" > "$OUT/norestore.log" 2>&1
    echo "norestore rc $?"
    tail -8 "$OUT/norestore.log"
fi
if [[ $SECTIONS == *calm* ]]; then
    timeout ${CALM_LIMIT:-200} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 50 --sections calm \
        --sizes ${CALM_SIZES:-1000,100000} --out "$OUT/calm" > "$OUT/calm.log" 2>&1
    echo "calm rc $?"
    tail -8 "$OUT/calm.log"
fi
if [[ $SECTIONS == *accuracy* ]]; then
    timeout ${ACC_LIMIT:-200} python3 benchmarks/accuracy.py --device cuda:0 --quick --no-numpy --no-plot \
        --variants "${ACC_VARIANTS:-seed (GS 15 it, approx sqrt)}" --out "$OUT/accuracy" > "$OUT/accuracy.log" 2>&1
    echo "accuracy rc $?"
    tail -8 "$OUT/accuracy.log"
fi
if [[ $SECTIONS == *soft* ]]; then  # compliant bending (XPBD) in the generic, register and tiled kernels; rigid: quality-default
    timeout ${SOFT_LIMIT:-300} python3 benchmarks/gpu_scale.py --device cuda:0 --frames 100 --sections designs \
        --design-quality default --default-sizes ${SOFT_SIZES:-1000,1000000} --design-kernels ${SOFT_KERNELS:-generic,unrolled,tiled} \
        --bending-compliance ${SOFT_BEND:-0.1} --out "$OUT/soft" > "$OUT/soft.log" 2>&1
    echo "soft rc $?"
    tail -6 "$OUT/soft.log"
fi
if [[ $SECTIONS == *carry* ]]; then
    timeout ${CARRY_LIMIT:-240} python3 benchmarks/carry_cost.py --device cuda:0 --fliers ${CARRY_SIZES:-1000,100000} \
        --frames 50 --json "$OUT/carry_cost.json" > "$OUT/carry_cost.log" 2>&1
    echo "carry rc $?"
    tail -8 "$OUT/carry_cost.log"
fi
if [[ $SECTIONS == *profile* ]]; then  # about a minute on a warm machine
    timeout 300 python3 benchmarks/frame_profile.py --device cuda:0 --sizes 1000,10000 --kernels unrolled,tiled \
        --json "$OUT/frame_profile.json" > "$OUT/frame_profile.log" 2>&1
    echo "profile rc $?"
    tail -16 "$OUT/frame_profile.log"
fi
