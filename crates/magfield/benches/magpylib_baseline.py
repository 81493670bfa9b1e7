# Baseline for the closing notes: magpylib (pip install magpylib) on the same machine as the criterion benches.
# Run: python3 crates/magfield/benches/magpylib_baseline.py
# Per-point cost of magpylib's current.Circle B field (vectorised over many points, and one point per call).
import time, numpy as np, magpylib as magpy
loop = magpy.current.Circle(current=1.0, diameter=2e-3)
rng = np.random.default_rng(1)
pts = rng.uniform(-3e-3, 3e-3, size=(100_000, 3))
loop.getB(pts[:10])
t = time.perf_counter(); B = loop.getB(pts); dt = time.perf_counter() - t
print(f"magpylib {magpy.__version__} Circle.getB, 100k points in one call: {dt/len(pts)*1e9:.1f} ns/point (B only)")
n = 2000
t = time.perf_counter()
for p in pts[:n]:
    loop.getB(p)
dt = time.perf_counter() - t
print(f"magpylib Circle.getB, one point per call: {dt/n*1e6:.1f} us/point (B only)")
# B + gradient by central differences: 6 extra evaluations per point, vectorised
h = 1e-9
t = time.perf_counter()
allp = np.concatenate([pts] + [pts + s*h*np.eye(3)[j] for j in range(3) for s in (1, -1)])
loop.getB(allp)
dt = time.perf_counter() - t
print(f"magpylib B + central-difference gradient (7 evals), vectorised: {dt/len(pts)*1e9:.1f} ns/point")
