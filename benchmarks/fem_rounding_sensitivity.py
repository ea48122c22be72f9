"""fem sensitivity to rounding: a 1e-15 relative change of the yaw record moves its estimates.

Run from the repository root: ``python benchmarks/fem_rounding_sensitivity.py LABEL``.
On 90b16d6 it printed a shift of 3.4e-5 (estimates) and 9.6e-5 (standard errors) after 151
iterations: fem results are defined only to ~1e-5 by its stopping rule, so any rounding-level
change of the servo simulation moves them by that much (the snapshot shows 1e-5 on yaw/roll fem).
Since fem pins its optimum (polishing cycles, issue 13) it prints 3.2e-9 and 2.2e-9 (69 iterations).
"""
import warnings, numpy as np, sidlib as sid, sys
warnings.simplefilter("ignore")
m = sid.read_maneuver("data/hawk/yaw_3211.csv")
r0 = sid.estimate(m, "yaw", method="fem")
# perturb the gyro record by 1e-15 relative (rounding level)
m.data["r"] = m.data["r"] * (1 + 1e-15)
r1 = sid.estimate(m, "yaw", method="fem")
print(sys.argv[1], "fem shift from 1e-15 perturbation:", float(((r1.params - r0.params) / r0.params).abs().max()),
      float(((r1.std_errors - r0.std_errors) / r0.std_errors).abs().max()), r0.iterations)
