"""Whether the finger columns' along/across products could be formed for all jaw angles at once, bit for bit:
numpy's matrix-vector product per jaw (what detector/footprint.py computes) against one matrix product for all
jaws and against the two multiply-adds written out, on 200 random sets of 1-20,000 points (m) and 8 unit jaws.
Run: python docs/results/detectors-2026-12-23b/matvec_bits.py; its output is in matvec_bits.txt beside it."""

import numpy as np

rng = np.random.default_rng(0)
matrix_differs = written_out_differs = 0
for _ in range(200):
    rel = rng.normal(0.0, 0.02, (int(rng.integers(1, 20000)), 2))
    jaws = rng.normal(size=(8, 2))
    jaws /= np.linalg.norm(jaws, axis=1, keepdims=True)
    per_jaw = np.column_stack([rel @ jaw for jaw in jaws])
    matrix_differs += not np.array_equal(per_jaw, rel @ jaws.T)
    written_out_differs += not np.array_equal(
        per_jaw, np.column_stack([rel[:, 0] * jaw[0] + rel[:, 1] * jaw[1] for jaw in jaws]))
print(f"of 200: one matrix product differs from per-jaw products in {matrix_differs}, "
      f"written-out multiply-adds in {written_out_differs} (numpy {np.__version__})")
