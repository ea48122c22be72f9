"""Simulate the generic example record loes_record.csv/.json (see README.md).

Truth: the low-order equivalent system of loes.toml with a short period of
wn = 4 rad/s, zeta = 0.6, a steady pitch-rate gain of -0.02 rad/s per cm of
stick and an equivalent delay of 0.06 s; input a logarithmic sweep of the
stick (2 cm, 0.02-1.5 Hz) over 120 s at 50 Hz; pitch-rate noise 0.05 deg/s
rms (seed 0).  Run from the repository root:

    python data/examples/make_loes_record.py
"""

import json
import pathlib

import numpy as np
import pandas as pd

import sidlib as sid

HERE = pathlib.Path(__file__).resolve().parent
TRUTH = {"b1": -0.05, "b0": -0.32, "a1": 4.8, "a0": 16.0, "tau": 0.06}


def main():
    model = sid.modelfile.load_model(HERE / "loes.toml").with_values(TRUTH)
    t = np.round(np.arange(0.0, 120.0, 0.02), 6)
    dx = sid.inputs.frequency_sweep(t, f0_hz=0.02, f1_hz=1.5, amplitude=2.0,
                                    method="logarithmic", start_s=2.0, duration_s=115.0)
    q = model.simulate(t, dx[None])[0]                                   # rad/s
    q_dps = np.rad2deg(q) + np.random.default_rng(0).normal(0.0, 0.05, t.size)
    pd.DataFrame({"t": t, "dx": dx, "q": q_dps}).to_csv(
        HERE / "loes_record.csv", index=False, float_format="%.6f")
    meta = {"inputs": ["dx"], "outputs": ["q"], "sample_rate_hz": 50.0,
            "units": {"t": "s", "dx": "cm", "q": "deg/s"},
            "description": "Simulated generic record for the LOES example (loes.toml): "
                           "stick sweep dx [cm], pitch rate q [deg/s]; not flight data.",
            "input": {"shape": "logarithmic sweep 0.02-1.5 Hz", "start_s": 2.0},
            "truth": TRUTH,
            "simulated_by": "data/examples/make_loes_record.py (seed 0)"}
    (HERE / "loes_record.json").write_text(json.dumps(meta, indent=2) + "\n")


if __name__ == "__main__":
    main()
