"""Simulated people: kinematic activity models, scripts of activities, and the
scatterer source the IF simulator reads.

Activities (``ACTIVITIES``): the paper's walking, falling, standing, rising, lying and
MMActivity's boxing, jacks (jumping jacks), jump and squats. Each is a function of
the time since it began that returns joint angles (:mod:`mmwave.sim.body`):

- walking after Boulic, Magnenat-Thalmann and Thalmann, "A global human walking model
  with real-time kinematic personification" (The Visual Computer 6, 1990), the model
  van Dorp and Groen used for radar micro-Doppler ("Human walking estimation with radar",
  IEE Proc. RSN 150, 2003): with the relative velocity ``RV = v / H_t`` (speed over
  hip height) the cycle lasts ``1.346 / sqrt(RV)`` s; hip flexion is a sinusoid of the
  cycle, the knee has the small stance flexion and the large swing flexion (about 60
  degrees) of gait data, the arms swing against the legs; the pelvis height follows
  from the stance leg (the compass-gait bounce at twice the step rate) and sways
  sideways at the cycle rate. Our amplitudes, not Boulic's tables;
- falling: loss of balance and an accelerating rotation about the feet, forward,
  backward or sideways, ``1 - cos`` in the angle (the speed peaks at impact), knees
  buckling and arms reaching out, 0.8 to 1.4 s in all;
- lying: flat on the floor with breathing (chest 3 to 8 mm, 12 to 20 breaths a minute)
  and a shift of an arm, a leg or the head every 1 to 3 s (breathing alone sits in the
  zero-Doppler bin that clutter removal empties);
- rising: the reverse rotation through a crouch (knees and hips flexed), 2 to 3.5 s;
- standing: postural sway (about 1 degree at 0.2 to 0.4 Hz) and breathing;
- boxing (alternating punches from a guard), jacks, jump (crouch, flight, landing),
  squats.

A :class:`Script` chains segments; between two activities the pose blends over a
transition of realistic length (:data:`TRANSITION_S`) whose frames are labelled
``transition``; a fall runs straight into lying, so neither needs one.
:class:`Human` turns a script into scatterer states for :func:`mmwave.sim.simulate_if`,
in the radar frame of a :class:`mmwave.mounting.Mounting` (robot ego-motion included),
with shadowing by the torso and, optionally, the mirror image in one wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..mounting import ROBHAR_AREA, ROBHAR_MOUNTING, Area, Mounting
from .body import PARTS, TORSO_PARTS, Body, neutral_pose, part_index, scatterer_positions

__all__ = ["ACTIVITIES", "PAPER_ACTIVITIES", "MMACTIVITY_ACTIVITIES", "TRANSITION_S", "Segment", "Script",
           "Human", "Wall", "FloorPoints", "random_script", "walking_cycle_s"]

PAPER_ACTIVITIES = ("walking", "falling", "standing", "rising", "lying")
MMACTIVITY_ACTIVITIES = ("boxing", "jacks", "jump", "squats", "walking")
ACTIVITIES = ("walking", "falling", "standing", "rising", "lying", "boxing", "jacks", "jump", "squats")

#: transition lengths (s) between activities; ``None`` key: any other pair
TRANSITION_S = {("falling", "lying"): 0.0, ("lying", "rising"): 0.4, ("rising", "standing"): 0.4,
                ("walking", "falling"): 0.2, ("standing", "falling"): 0.2, None: 0.6}

_FALL_END = np.pi / 2 - 0.06  # a fallen body lies almost flat


def _smooth(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def walking_cycle_s(speed_mps: float, body: Body) -> float:
    """Boulic's gait-cycle duration ``1.346 / sqrt(v / H_t)`` (s)."""
    return 1.346 / np.sqrt(max(speed_mps, 0.05) / body.leg_m)


def _bump(phase, centre, width):
    d = (phase - centre + 0.5) % 1.0 - 0.5
    return np.exp(-0.5 * (d / width) ** 2)


# --- activity models: pose(tau, params, body) -> dict of arrays; root in the segment's frame ---

def _walking(tau, p, body):
    v = p["speed_mps"]
    rv = v / body.leg_m
    phase = tau / walking_cycle_s(v, body) + p.get("phase0", 0.0)
    q = neutral_pose(len(tau))
    for side, off in (("r", 0.0), ("l", 0.5)):
        ph = phase + off
        q[f"hip_{side}"] = 0.08 + (0.22 + 0.08 * rv) * np.cos(2 * np.pi * ph)
        q[f"knee_{side}"] = 0.05 + 0.25 * _bump(ph, 0.12, 0.07) + (0.75 + 0.12 * rv) * _bump(ph, 0.72, 0.10)
        q[f"sh_{side}"] = -(0.20 + 0.15 * rv) * np.cos(2 * np.pi * ph)
        q[f"elb_{side}"] = 0.35 + 0.15 * (1 + np.sin(2 * np.pi * ph))
    q["trunk"] = 0.06 + 0.02 * np.cos(4 * np.pi * phase)
    q["twist"] = 0.06 * np.cos(2 * np.pi * phase)
    q["root_y"] = v * tau  # along the heading
    q["root_x"] = 0.02 * np.sin(2 * np.pi * phase)
    return q


def _fall_axes(direction):
    return {"forward": ("tilt_fwd", 1.0), "backward": ("tilt_fwd", -1.0), "left": ("tilt_side", -1.0),
            "right": ("tilt_side", 1.0)}[direction]


def _falling(tau, p, body):
    u = np.clip(tau / p["duration_s"], 0, 1)
    q = neutral_pose(len(tau))
    # a quarter of the time losing balance (slow lean), then the accelerating drop
    lean = 0.12 * _smooth(u / 0.25)
    drop = (_FALL_END - 0.12) * (1 - np.cos(np.pi / 2 * np.clip((u - 0.25) / 0.75, 0, 1)))
    key, sign = _fall_axes(p["direction"])
    q[key] = sign * (lean + drop)
    buckle = np.sin(np.pi * u)
    for side in "lr":
        q[f"knee_{side}"] = 0.7 * buckle
        q[f"hip_{side}"] = 0.45 * buckle
        q[f"sh_{side}"] = (1.4 if p["direction"] == "forward" else 0.6) * _smooth(u / 0.6)
        q[f"sh_ab_{side}"] = 0.08 + (0.9 if key == "tilt_side" else 0.2) * _smooth(u / 0.6)
    q["trunk"] = 0.3 * buckle
    q["pivot_h"] = 0.1 * u ** 2
    return q


def _lying(tau, p, body):
    q = neutral_pose(len(tau))
    key, sign = _fall_axes(p["direction"])
    q[key] = sign * _FALL_END + 0.0 * tau
    q["pivot_h"][:] = 0.1
    q["breath"] = p["breath_m"] * np.sin(2 * np.pi * p["breath_hz"] * tau + p.get("phase0", 0.0))
    for side in "lr":
        q[f"sh_{side}"][:] = 1.4 if p["direction"] == "forward" else 0.6
        q[f"sh_ab_{side}"][:] = 0.3
    # nobody lies perfectly still: now and then an arm, a leg or the head shifts
    for t_c, which, amp, width in p.get("fidgets", ()):
        key = _FIDGET_KEYS[int(which) % len(_FIDGET_KEYS)]
        q[key] = q[key] + amp * np.exp(-0.5 * ((tau - t_c) / width) ** 2)
    return q


_FIDGET_KEYS = ("sh_l", "sh_r", "knee_l", "knee_r", "elb_l", "elb_r", "twist")


def _fidgets(rng, every_s=(1.0, 3.0), n: int = 24) -> np.ndarray:
    """``(n, 4)`` events: centre time (s), which joint, amplitude (rad), width (s)."""
    t = np.cumsum(rng.uniform(*every_s, n)) - rng.uniform(0, every_s[1])
    return np.column_stack([t, rng.integers(0, len(_FIDGET_KEYS), n), rng.uniform(0.15, 0.5, n)
                            * rng.choice([-1, 1], n), rng.uniform(0.2, 0.45, n)])


def _rising(tau, p, body):
    u = np.clip(tau / p["duration_s"], 0, 1)
    q = neutral_pose(len(tau))
    key, sign = _fall_axes(p["direction"])
    q[key] = sign * _FALL_END * (1 - _smooth(u))
    crouch = np.sin(np.pi * u) ** 2
    for side in "lr":
        q[f"knee_{side}"] = 1.6 * crouch
        q[f"hip_{side}"] = 1.3 * crouch
        q[f"sh_{side}"] = 0.05 + 0.8 * crouch
    q["trunk"] = 0.5 * crouch
    q["pivot_h"] = 0.1 * (1 - _smooth(u))
    return q


def _standing(tau, p, body):
    q = neutral_pose(len(tau))
    ph = p.get("phase0", 0.0)
    q["tilt_fwd"] = 0.015 * np.sin(2 * np.pi * p["sway_hz"] * tau + ph)
    q["tilt_side"] = 0.01 * np.sin(2 * np.pi * 1.3 * p["sway_hz"] * tau + 2 * ph)
    q["breath"] = 0.003 * np.sin(2 * np.pi * p["breath_hz"] * tau + ph)
    return q


def _boxing(tau, p, body):
    q = neutral_pose(len(tau))
    f = p["rate_hz"]
    for side, off in (("r", 0.0), ("l", 0.5)):
        punch = np.maximum(0, np.sin(2 * np.pi * (f * tau + off + p.get("phase0", 0.0)))) ** 2
        q[f"sh_{side}"] = 1.1 + 0.45 * punch
        q[f"elb_{side}"] = 1.9 * (1 - punch) + 0.1
        q[f"sh_ab_{side}"] = 0.25 * (1 - punch)
    pr = np.maximum(0, np.sin(2 * np.pi * (f * tau + p.get("phase0", 0.0))))
    pl = np.maximum(0, np.sin(2 * np.pi * (f * tau + 0.5 + p.get("phase0", 0.0))))
    q["twist"] = 0.3 * (pl - pr)
    for side in "lr":
        q[f"knee_{side}"][:] = 0.35
        q[f"hip_{side}"][:] = 0.2
    q["trunk"][:] = 0.15
    return q


def _jacks(tau, p, body):
    q = neutral_pose(len(tau))
    a = 0.5 * (1 - np.cos(2 * np.pi * p["rate_hz"] * tau))
    for side in "lr":
        q[f"sh_ab_{side}"] = 0.15 + 2.6 * a
        q[f"elb_{side}"][:] = 0.15
        q[f"hip_ab_{side}"] = 0.04 + 0.28 * a
        q[f"knee_{side}"] = 0.1 + 0.15 * a
    q["lift"] = 0.06 * np.maximum(0, np.sin(2 * np.pi * 2 * p["rate_hz"] * tau)) ** 2
    return q


def _jump(tau, p, body):
    q = neutral_pose(len(tau))
    u = (p["rate_hz"] * tau) % 1.0
    crouch = np.where(u < 0.35, np.sin(np.pi * u / 0.35), 0) + np.where(u > 0.7, np.sin(np.pi * (u - 0.7) / 0.3), 0)
    flight = np.where((u >= 0.35) & (u <= 0.7), 1 - ((u - 0.525) / 0.175) ** 2, 0)  # ballistic arc
    for side in "lr":
        q[f"knee_{side}"] = 1.1 * crouch
        q[f"hip_{side}"] = 0.9 * crouch
        q[f"sh_{side}"] = -0.5 * crouch + 1.8 * flight
    q["trunk"] = 0.4 * crouch
    q["lift"] = p["height_m"] * flight
    return q


def _squats(tau, p, body):
    q = neutral_pose(len(tau))
    d = 0.5 * (1 - np.cos(2 * np.pi * tau / p["period_s"]))
    for side in "lr":
        q[f"knee_{side}"] = 1.75 * d
        q[f"hip_{side}"] = 1.45 * d
        q[f"sh_{side}"] = 0.05 + 1.4 * d
        q[f"elb_{side}"][:] = 0.1
    q["trunk"] = 0.55 * d
    return q


_MODELS = {"walking": _walking, "falling": _falling, "lying": _lying, "rising": _rising, "standing": _standing,
           "boxing": _boxing, "jacks": _jacks, "jump": _jump, "squats": _squats}


def _default_params(activity: str, rng, body: Body) -> dict:
    u = rng.uniform
    d = rng.choice(["forward", "backward", "left", "right"])
    return {
        "walking": lambda: {"speed_mps": u(0.6, 1.5), "phase0": u(0, 1)},
        "falling": lambda: {"direction": d, "duration_s": u(0.8, 1.4)},
        "lying": lambda: {"direction": d, "breath_m": u(0.003, 0.008), "breath_hz": u(0.2, 0.33), "phase0": u(0, 6),
                          "fidgets": _fidgets(rng)},
        "rising": lambda: {"direction": d, "duration_s": u(2.0, 3.5)},
        "standing": lambda: {"sway_hz": u(0.2, 0.4), "breath_hz": u(0.2, 0.33), "phase0": u(0, 6)},
        "boxing": lambda: {"rate_hz": u(0.9, 1.6), "phase0": u(0, 1)},
        "jacks": lambda: {"rate_hz": u(0.8, 1.2)},
        "jump": lambda: {"rate_hz": u(0.6, 0.9), "height_m": u(0.15, 0.3)},
        "squats": lambda: {"period_s": u(2.2, 3.5)},
    }[activity]()


@dataclass
class Segment:
    """One activity for ``duration_s`` seconds; ``heading_deg`` turns the body
    (0: facing away from the radar, along +Y), ``params`` override the model's."""

    activity: str
    duration_s: float
    heading_deg: float | None = None
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.activity not in _MODELS:
            raise ConfigError(f"unknown activity {self.activity!r}; expected one of {ACTIVITIES}",
                              field="activity")
        if not self.duration_s > 0:
            raise ConfigError(f"{self.activity}: duration must be > 0 s, found {self.duration_s}",
                              field="duration_s")


class Script:
    """Activities in sequence, starting at floor position ``start_xy`` (m).

    The timeline alternates activities and transitions; :meth:`pose` evaluates joint
    angles at any times, :meth:`labels` the ground truth (``transition`` in blends).
    Falling, lying and rising keep one fall direction unless a segment sets its own.
    """

    def __init__(self, segments, start_xy=(0.0, 2.5), body: Body | None = None, seed=None):
        self.body = body = body or Body()
        rng = np.random.default_rng(seed)
        self.segments = [Segment(s.activity, s.duration_s, s.heading_deg, dict(s.params)) if isinstance(s, Segment)
                         else Segment(*s) for s in segments]
        if not self.segments:
            raise ConfigError("a script needs at least one segment", field="segments")
        heading = float(rng.uniform(-180, 180))
        direction = None
        self._timeline = []  # (t0, t1, kind, data)
        t = 0.0
        root = np.array(start_xy, dtype=float)
        prev = None
        for seg in self.segments:
            params = {**_default_params(seg.activity, rng, body), **seg.params}
            if seg.activity in ("falling", "lying", "rising"):
                if "direction" in seg.params or direction is None:
                    direction = params["direction"]
                params["direction"] = direction
            else:
                direction = None
            h = np.radians(seg.heading_deg) if seg.heading_deg is not None else np.radians(heading)
            if prev is not None:
                d = TRANSITION_S.get((prev, seg.activity), TRANSITION_S[None])
                if d > 0:
                    self._timeline.append((t, t + d, "transition", None))
                    t += d
            self._timeline.append((t, t + seg.duration_s, seg.activity, (params, root.copy(), h)))
            end = _MODELS[seg.activity](np.array([seg.duration_s]), params, body)
            root = root + _rotate(end["root_x"][0], end["root_y"][0], h)
            heading = np.degrees(h)
            t += seg.duration_s
            prev = seg.activity
        self.duration_s = t
        # transitions blend the neighbouring activities' end and start poses
        acts = [i for i, e in enumerate(self._timeline) if e[2] != "transition"]
        self._blends = {}
        for a, b in zip(acts, acts[1:]):
            if b == a + 1:
                continue
            self._blends[a + 1] = (self._eval(a, np.array([self._timeline[a][1]])),
                                   self._eval(b, np.array([self._timeline[b][0]])))

    @property
    def timeline(self) -> list[tuple[float, float, str]]:
        """``(start_s, end_s, label)`` of every activity and transition."""
        return [(a, b, k) for a, b, k, _ in self._timeline]

    def _eval(self, i, t):
        t0, _, act, (params, root, h) = self._timeline[i]
        q = _MODELS[act](t - t0, params, self.body)
        dx, dy = q["root_x"], q["root_y"]
        off = _rotate(dx, dy, h)
        q["root_x"], q["root_y"] = root[0] + off[0], root[1] + off[1]
        q["heading"] = q["heading"] + h
        return q

    def pose(self, t) -> dict:
        """Joint angles and placement (:data:`mmwave.sim.body.POSE_KEYS`) at times ``t``
        (1-D, s); before 0 and after the end the first and last poses hold."""
        t = np.clip(np.asarray(t, dtype=float).ravel(), 0.0, self.duration_s)
        out = neutral_pose(len(t))
        for i, (t0, t1, kind, _) in enumerate(self._timeline):
            last = i == len(self._timeline) - 1
            m = (t >= t0) & ((t < t1) | (last & (t <= t1)))
            if not m.any():
                continue
            if kind == "transition":
                qa, qb = self._blends[i]
                w = _smooth((t[m] - t0) / (t1 - t0))
                for k in out:
                    if k == "heading":  # the shorter way round
                        dh = (qb[k][0] - qa[k][0] + np.pi) % (2 * np.pi) - np.pi
                        out[k][m] = qa[k][0] + w * dh
                    else:
                        out[k][m] = (1 - w) * qa[k][0] + w * qb[k][0]
            else:
                q = self._eval(i, t[m])
                for k in out:
                    out[k][m] = q[k]
        return out

    def labels(self, t) -> np.ndarray:
        """Ground-truth label ``(len(t),)`` str at times ``t`` (s)."""
        t = np.asarray(t, dtype=float).ravel()
        out = np.full(len(t), self._timeline[-1][2], dtype=object)
        for t0, t1, kind, _ in reversed(self._timeline):
            out[(t >= t0) & (t < t1)] = kind
        return out.astype(str)


def _rotate(dx, dy, h):
    """Body-frame offsets (dx right, dy forward) to the floor frame for heading ``h``."""
    c, s = np.cos(h), np.sin(h)
    return np.array([c * dx + s * dy, -s * dx + c * dy])


@dataclass(frozen=True)
class Wall:
    """A flat wall ``x = x_m`` (floor frame) that mirrors the body: the double-bounce
    path radar-wall-body-wall-radar appears as the mirror image, with the power
    reflection ``reflectivity`` applied twice."""

    x_m: float = 2.5
    reflectivity: float = 0.3


class FloorPoints:
    """Static scatterers given in the floor frame (furniture, walls): seen from a moving
    robot they move, with the ego-motion Doppler."""

    def __init__(self, positions_m, rcs_m2, mounting: Mounting = ROBHAR_MOUNTING, seed=None):
        self.positions = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        self.rcs = np.broadcast_to(np.asarray(rcs_m2, dtype=float), (len(self.positions),)).copy()
        self.mounting = mounting
        self.phase_rad = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(self.positions))

    @classmethod
    def random_room(cls, n: int, mounting: Mounting = ROBHAR_MOUNTING, seed=None, area: Area = ROBHAR_AREA):
        """``n`` pieces of furniture around the monitored area (0 to 1.2 m high)."""
        rng = np.random.default_rng(seed)
        x = rng.uniform(area.x_m[0] - 1.0, area.x_m[1] + 1.0, n)
        y = rng.uniform(area.y_m[0] - 0.5, area.y_m[1] + 1.5, n)
        z = rng.uniform(0.0, 1.2, n)
        rcs = np.exp(rng.uniform(np.log(0.05), np.log(3.0), n))
        return cls(np.stack([x, y, z], -1), rcs, mounting, seed=rng.integers(2 ** 31))

    def state(self, t):
        t = np.asarray(t, dtype=float)
        p = np.broadcast_to(self.positions, (*t.shape, *self.positions.shape))
        pos, vel = self.mounting.floor_to_radar(p, np.zeros_like(p), t)
        return pos, vel, np.broadcast_to(self.rcs, pos.shape[:-1]), np.full(len(self.rcs), np.nan)


class Human:
    """A scripted person as a scatterer source (see :class:`mmwave.sim.scene.ScatterSource`).

    Parameters
    ----------
    script : Script
    mounting : Mounting
        The radar's pose; positions come out in its radar frame at each time.
    occlusion : bool
        Shadow scatterers behind the torso (seen from the radar): their cross-section
        drops by ``shadow_db``.
    wall : Wall, optional
        Adds the body's mirror image in a side wall (multipath ghosts).
    seed : int
        Reflection phases of the scatterers.
    """

    def __init__(self, script: Script, mounting: Mounting = ROBHAR_MOUNTING, *, occlusion: bool = True,
                 shadow_db: float = 15.0, wall: Wall | None = None, seed=None):
        self.script, self.mounting, self.occlusion = script, mounting, occlusion
        self.shadow = 10 ** (-shadow_db / 10)
        self.wall = wall
        k = len(PARTS) * (2 if wall is not None else 1)
        self.phase_rad = np.random.default_rng(seed).uniform(0, 2 * np.pi, k)
        self._torso = [part_index(p) for p in TORSO_PARTS]

    @property
    def body(self) -> Body:
        return self.script.body

    def floor_state(self, t, dt: float = 1e-3):
        """Floor-frame positions and velocities ``(*t.shape, 22, 3)`` (velocity by a
        central difference over ``dt``)."""
        t = np.asarray(t, dtype=float)
        flat = t.ravel()
        p = scatterer_positions(self.script.pose(flat), self.body)
        pa = scatterer_positions(self.script.pose(flat + dt), self.body)
        pb = scatterer_positions(self.script.pose(flat - dt), self.body)
        shape = (*t.shape, len(PARTS), 3)
        for q in (p, pa, pb):  # nothing goes through the floor (a lying body's limbs rest on it)
            q[..., 2] = np.maximum(q[..., 2], 0.02)
        return p.reshape(shape), ((pa - pb) / (2 * dt)).reshape(shape)

    def state(self, t):
        t = np.asarray(t, dtype=float)
        pf, vf = self.floor_state(t)
        rcs = np.broadcast_to(self.body.rcs_m2, pf.shape[:-1]).copy()
        if self.wall is not None:
            mirror = np.array([-1.0, 1.0, 1.0])
            pf = np.concatenate([pf, (2 * self.wall.x_m * np.array([1.0, 0, 0]) + pf * mirror)], axis=-2)
            vf = np.concatenate([vf, vf * mirror], axis=-2)
            rcs = np.concatenate([rcs, rcs * self.wall.reflectivity ** 2], axis=-1)
        pos, vel = self.mounting.floor_to_radar(pf, vf, t)
        if self.occlusion:
            rcs = rcs * np.where(self._shadowed(pos), self.shadow, 1.0)
        return pos, vel, rcs, np.full(pos.shape[-2], np.nan)

    def _shadowed(self, pos) -> np.ndarray:
        """``(*t, K)``: the line of sight to the scatterer passes through the torso
        (three spheres of the torso radius on chest, abdomen and pelvis) in front of it."""
        n = len(PARTS)
        r = np.linalg.norm(pos, axis=-1)
        u = pos / r[..., None]
        out = np.zeros(pos.shape[:-1], dtype=bool)
        rad = self.body.torso_radius_m
        for copy in range(pos.shape[-2] // n):
            sl = slice(copy * n, (copy + 1) * n)
            for j in self._torso:
                c = pos[..., copy * n + j, :][..., None, :]  # (*t, 1, 3)
                along = np.sum(c * u[..., sl, :], axis=-1)  # distance of the sphere centre along each ray
                perp = np.linalg.norm(c - along[..., None] * u[..., sl, :], axis=-1)
                hit = (perp < rad) & (along < r[..., sl] - rad)
                hit[..., j] = False
                out[..., sl] |= hit
        return out

    def frame_labels(self, frame_t) -> np.ndarray:
        return self.script.labels(frame_t)


def random_script(activities, *, duration_s=(4.0, 8.0), durations=None, body: Body | None = None,
                  area: Area = ROBHAR_AREA, seed=None) -> Script:
    """A script of the given activity names in order, each of a random duration within
    ``duration_s`` (falls: their own 0.8 to 1.4 s; rising: 2 to 3.5 s) or of the given
    ``durations``, a random subject (1.55 to 1.95 m, build 0.85 to 1.2) placed in
    ``area``; walks head across the area and are shortened (random durations) or slowed
    (given ones) to stay inside it."""
    rng = np.random.default_rng(seed)
    fixed = list(durations) if durations is not None else None
    body = body or Body(float(rng.uniform(1.55, 1.95)), float(rng.uniform(0.85, 1.2)))
    start = area.sample(rng, margin_m=0.6)
    heading = float(rng.uniform(-180, 180))
    pos = start.copy()
    segs = []
    for i, act in enumerate(activities):
        dur = float(rng.uniform(*duration_s))
        params = {}
        if act == "falling":
            dur = float(rng.uniform(0.8, 1.4))
        elif act == "rising":
            dur = float(rng.uniform(2.0, 3.5))
        if fixed is not None:
            dur = float(fixed[i])
        if act == "walking":
            centre = np.array([np.mean(area.x_m), np.mean(area.y_m)])
            speed = float(rng.uniform(0.6, 1.5))
            if fixed is None:
                to_c = np.degrees(np.arctan2(*(centre - pos)))
                heading = float(to_c + rng.uniform(-50, 50))
            else:  # a given duration: pick the start (first segment) and heading with most room
                best = None
                for _ in range(40):
                    p0 = area.sample(rng, margin_m=0.6) if not segs else pos
                    hd = float(rng.uniform(-180, 180))
                    r = _distance_to_edge(p0, np.array([np.sin(np.radians(hd)), np.cos(np.radians(hd))]), area, 0.3)
                    if best is None or r > best[0]:
                        best = (r, p0, hd)
                _, pos, heading = best
                if not segs:
                    start = pos.copy()
            h = np.radians(heading)
            d = np.array([np.sin(h), np.cos(h)])
            room = _distance_to_edge(pos, d, area, margin=0.3)
            if fixed is None:
                dur = float(np.clip(min(dur, room / speed), 1.5, None))
            speed = min(speed, room / dur) if room > 0 else 0.6
            params = {"speed_mps": max(speed, 0.5)}
            pos = pos + d * params["speed_mps"] * dur
        segs.append(Segment(act, dur, heading, params))
    return Script(segs, start_xy=start, body=body, seed=rng.integers(2 ** 31))


def _distance_to_edge(p, d, area: Area, margin: float) -> float:
    best = np.inf
    for axis, (lo, hi) in enumerate((area.x_m, area.y_m)):
        if d[axis] > 1e-9:
            best = min(best, (hi - margin - p[axis]) / d[axis])
        elif d[axis] < -1e-9:
            best = min(best, (lo + margin - p[axis]) / d[axis])
    return float(max(best, 0.0))
