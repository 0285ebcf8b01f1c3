"""A synthetic set built like a foreign lab's recordings, from this project's phantom and skin model.

Issue 15's set from another capacitive skin: 17 actions × 16 palpations, 4 of every 16 over a
nodule (1:3); 7 taxels × 35 samples; raw counts in the thousands, with offsets that differ from
palpation to palpation. ``foreign_like_dataset`` makes one on Training Phantom 1 (10 mm nodules
under 12 mm of silicone, and inclusion-free sites):

- **actions**: 16 light presses (1.5 mm) with every on/off combination of the tilt parameters
  (A_rx, A_ry, ω_rx, ω_ry; the project's on/off actions 0, 1, 2, 3, 8, …, 27) and one deep press
  (on/off action 4: the press held A_z deeper, 8.5 mm with ``action_seed`` 0). **The deep press is
  the best action by construction**: the docs' realism note — a light press varies by a third from
  palpation to palpation with the ±0.5 mm depth registration, more than a lump 12 mm down adds;
  a press driven deeper is set by the motion and feels it;
- **palpations**: each one planned as the rig plans it (``plan_palpation``: the same site and depth
  jitter, the pad facing the surface) and felt by the same contact model (``contact_patch``) and
  skin (``TactileSkin``, its noise and gain spread). What is left out, for speed (≈ 1 s for the set
  instead of ≈ 70 s of arm simulation): the follower's dynamics. The pad follows its path exactly, so
  there is no tracking error and no 8 N force ceiling backing it off;
- **samples**: 5 at rest (the pad 5 mm above the surface, before the descent) then 30 over the 3 s
  action (``rest_samples`` = 5 in the file);
- **raw counts**: 7 of the pad's 24 taxels (its two middle rows' four central columns, less one), each
  ``COUNTS_PER_N`` × its normal force (N) on top of a fixed per-taxel level (2000–6000 counts) and a
  per-palpation offset (a drift common to the taxels, SD 300 counts, and per taxel, SD 50), rounded
  to whole counts.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.exploration.actions import ExplorerConfig, on_off_actions
from palpation_ros.exploration.dataset import PalpationDataset
from palpation_ros.exploration.plan import palpation_rng, plan_palpation, skin_rng
from palpation_ros.phantoms.contact import Pad, PadConfig, contact_patch
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

PHANTOM = "training_phantom_1"
LIGHT_PRESSES = [(i & 3) | (i >> 2) << 3 for i in range(16)]   # on/off bits 0, 1, 3, 4: A_rx, A_ry, ω_rx, ω_ry
DEEP_PRESS = 4                      # bit A_z: the press held deeper
BEST_ACTION_NAME = "deep_press"
NODULE, FREE = "10mm", "none"
PER_ACTION, OVER_NODULE = 16, 4
REST_SAMPLES, ACTION_SAMPLES = 5, 30
TAXELS = [7, 8, 9, 10, 13, 14, 15]  # row-major indices on the 4 × 6 pad
COUNTS_PER_N = 1000.0
VELOCITY_STEP_S = 1e-3              # central difference of the pad path, for the contact's damping and friction


def action_names() -> dict[int, str]:
    """On/off action id → the name the foreign-like file gives it."""
    names = {a: f"light_{'_'.join(n for bit, n in ((0, 'rx'), (1, 'ry'), (3, 'wrx'), (4, 'wry')) if a >> bit & 1) or 'static'}"
             for a in LIGHT_PRESSES}
    names[DEEP_PRESS] = BEST_ACTION_NAME
    return names


def _pad_twist(plan, t_s):
    from pinocchio import log3

    (p0, r0), (p1, r1) = plan.pose(t_s - VELOCITY_STEP_S), plan.pose(t_s + VELOCITY_STEP_S)
    return (p1 - p0) / (2 * VELOCITY_STEP_S), r0 @ log3(r0.T @ r1) / (2 * VELOCITY_STEP_S)


def foreign_like_dataset(seed: int = 0, named_actions: bool = True, params_file=None) -> PalpationDataset:
    """17 actions × 16 palpations (4 over a nodule), 7 taxels × 35 samples of raw counts; see the module."""
    from palpation_ros.robots.panda_model import PandaConfig, PandaModel

    sections = read_params_file(params_file)
    shared = node_params(sections, "/**")
    config = ExplorerConfig.load(time_samples=ACTION_SAMPLES)
    params = on_off_actions(config)
    phantom = Phantom.load(PHANTOM)
    pad = Pad(PadConfig.from_params(shared))
    skin = TactileSkin(pad, TactileConfig.from_params(node_params(sections, "tactile_sensor")), seed=seed)
    model = PandaModel(PandaConfig.from_params(shared))
    _, down = model.tool_pose(model.ready_q)
    rng = np.random.default_rng([seed, 15])
    level = rng.uniform(2000.0, 6000.0, len(TAXELS))
    names = action_names()
    X, action, label = [], [], []
    for a in LIGHT_PRESSES + [DEEP_PRESS]:
        for j in range(PER_ACTION):
            c, ci = (NODULE, 0) if j < OVER_NODULE else (FREE, 1)
            sites = [s for s in phantom.sites if s.label == c]
            plan = plan_palpation(phantom, sites[j % len(sites)], params[a], config, down, palpation_rng(seed, a, ci, j))
            skin.rng = skin_rng(seed, a, ci, j)
            times = np.r_[np.zeros(REST_SAMPLES), plan.sample_times_s]
            normal = []
            for t in times:
                position, rotation = plan.pose(t)
                velocity, angular = _pad_twist(plan, t) if t > 0 else (np.zeros(3), np.zeros(3))
                reading = skin.read(contact_patch(phantom, pad, position, rotation, velocity, angular))
                normal.append(reading[..., 0].ravel()[TAXELS])
            offset = rng.normal(0.0, 300.0) + rng.normal(0.0, 50.0, len(TAXELS))
            X.append(np.round(level + offset + COUNTS_PER_N * np.array(normal)))
            action.append(names[a] if named_actions else a)
            label.append(c)
    return PalpationDataset(np.array(X), np.array(action), np.array(label),
                            None if named_actions else params, rest_samples=REST_SAMPLES)


def best_action(named_actions: bool = True):
    """The action that is best by construction, as the file names it."""
    return BEST_ACTION_NAME if named_actions else DEEP_PRESS
