"""The 3 s gust runs of RESULTS section 4, nineteenth session, as run: the accuracy scene's three fliers
at the default settings over wind seeds 1-8, with the constraints projected in the kinds' order given
(01234: grid order; 34201: bending, shear, structural).  python wind_seeds.py 34201
"""
import sys, numpy as np
import warp as wp; wp.config.quiet=True
import warpboard as wb
from warpboard import grid
from warpboard.accuracy import A4
orig = grid.build_constraints
order = [int(c) for c in sys.argv[1]]
def reordered(nx, ny):
    i, j, k = orig(nx, ny)
    rank = np.array([order.index(x) for x in range(5)])[k]
    p = np.argsort(rank, kind="stable")
    return i[p].copy(), j[p].copy(), k[p].copy()
grid.build_constraints = reordered
res=[]
for seed in range(1, 9):
    cfg = wb.SimConfig(wind=wb.Wind(velocity=(1.5, 0.0, 0.3), gust=0.8, seed=seed))
    b = wb.Board(config=cfg, device="cpu")
    fs=[b.add_flier(A4, (512, 512), center=(0.4, 0.7), pins=[(0.0, 1.0), (1.0, 1.0)]),
    b.add_flier((0.148, 0.210), (1024, 1024), center=(1.0, 0.7), pins=[(0.5, 1.0)]),
    b.add_flier((0.2, 0.2), (2048, 2048), center=(1.6, 0.7), pins=[(0, 0), (0, 1), (1, 0), (1, 1)])]
    mx=np.zeros((3,)); rm=np.zeros(3)
    for t in range(180):
        b.step()
        for k,f in enumerate(fs):
            s=wb.flier_stretch(b,f)
            mx[k]=max(mx[k], s["max"]); rm[k]+=s["rms"]/180
    res.append((mx, rm))
    print(sys.argv[1], seed, "max", mx.round(3), "rms", rm.round(5), flush=True)
mx=np.array([r[0] for r in res]); rm=np.array([r[1] for r in res])
print(sys.argv[1], "MEAN max", mx.mean(0).round(3), "median max", np.median(mx,0).round(3), "mean rms", rm.mean(0).round(5))
