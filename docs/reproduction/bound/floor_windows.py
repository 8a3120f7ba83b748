"""Where the error floor of the working band sits: 1 s windowed bounds around the singular points of G.

Run: python docs/reproduction/bound/floor_windows.py > docs/reproduction/bound/floor_windows.txt
"""

import warnings

import numpy as np

from dobc_ros.analysis.symbolic import checked_dynamics
from dobc_ros.analysis.tracking_bound import BoundSettings, windowed_bounds
from dobc_ros.core.build import build_plant, build_reference
from dobc_ros.core.config import load_params_file, validate

warnings.simplefilter("ignore")
v, _ = validate(load_params_file("config/paper_sec5_working.yaml"))
plant, ref = build_plant(v), build_reference(v)
f = checked_dynamics(plant, np.asarray(v["initial_state"]))
lo, up = np.asarray(v["saturation_lower"]), np.asarray(v["saturation_upper"])
t = np.linspace(0, 25, 25001)
Y = np.array([ref(s, 1) for s in t])
x22 = Y[:, 1, 1]
print("x22 = 0 at", np.round(t[1:][np.diff(np.sign(x22)) != 0], 3))
print("y1d = y2d = 0 at", np.round(t[(np.abs(Y[:, 0, 0]) < 2e-3) & (np.abs(Y[:, 0, 1]) < 2e-3)], 2))
st = BoundSettings(window=1.0, window_step=0.5, window_box=1.0)
for w in windowed_bounds(plant, v, f, ref, lo, up, 9.0, 4.0, st):
    print(w["start"], w["start"] + 1, round(w["bound"], 6), w["status"])

# the same windows around t = 2 pi with the working band widened 10x more (u1 x150, u2 x25): is the floor the band's?
for w in windowed_bounds(plant, v, f, ref, 10 * lo, 10 * up, 7.5, 5.5, BoundSettings(window=1.0, window_step=0.5, window_box=1.0)):
    print("band x10 of working:", w["start"], w["start"] + 1, round(w["bound"], 6), w["status"])
