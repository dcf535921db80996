"""Seeded motion-capture simulator of the partial IKEA-chair assembly (thesis Sec 3.3-3.4.1).

The thesis's PhaseSpace recordings are not public. This module simulates them: for every
trial, the (x, y, z) signal of the right hand (RH) and the left hand (LH) -- each the average
of the eight glove markers in the thesis -- and of the two tracked rigid bodies, the frame and
the main component (Obj, 6 channels), in metres, plus a ground-truth primitive label per step.
Real recordings are loaded with :func:`load_npz` / :func:`from_trials` (layout below); nothing
is downloaded.

Task (Sec 3.3): (i) both pegs into the frame or the main component (a participant's choice),
(ii) both nuts into the sides of the main component, (iii) attach the frame onto the main
component, (iv) both screws into the frame's holes, (v) twist the screws in with the
screwdriver. Small objects (pegs, nuts, screws, screwdriver) lie in a cluster to the
participant's right, at spots permuted at random in every trial (so where the hand goes does
not tell which small object it takes); the frame lies to the left, the main component in the
middle. Small objects are not tracked (as in the thesis): their pick-ups only show in the hand
signals, while big-object pick-ups move both hands and the object signal.

Every action is a chain of segments with a primitive label (:data:`PRIMITIVES`): ``idle``,
``reach``, ``pick_up_<object>``, ``transport``, ``place``, ``attach``, ``screw_in``,
``release``. Hands and objects move between segment way-points with minimum-jerk profiles;
pick-ups add a grasp dip, ``screw_in`` a wrist-twist oscillation, and every signal gets
participant-specific tremor (white noise) and slow postural drift (random sinusoids).

Participants (28 by default) have their own style, drawn once from the seed: speed, idle
habit, seating offset, resting posture of each hand, where the frame and the main component
stand in their session, lift height, tremor, twist rhythm, whether pegs go into the frame or the
main component, nuts before or after pegs, how often the left hand picks small objects, whether
the left hand steadies the main component, whether they reposition the main component. Each
performs 5-10 trials (158 in all by default, as in the thesis); trials get faster with practice.

Timing: the simulator runs at :data:`RATE_HZ` = 80 Hz, so a 400-step window lasts 5 s (the
thesis's "approximately 5 seconds"; its "1.25 Hz" cannot be reconciled with 400-step windows of
5 s and ~25 windows per 2'10" trial, which imply about 77 Hz). Trials last about 1 to 4 minutes
(thesis: 57 s to 4'21", mean 2'10").

Implementation: the segment script of a trial (a few dozen segments) and the raw noise arrays
are drawn on the host from a NumPy generator seeded by the JAX key (so a key fixes the data
set); the per-step rendering of all trials (segment lookup, minimum-jerk interpolation, dips,
twists, tremor and drift) is one jitted, vmapped call over trials padded to a common length.
The default 158-trial simulation takes about 5-10 s on 2 cores.

NPZ layout (:func:`save_npz` / :func:`load_npz`), N trials padded to T steps:

* ``rh`` (N, T, 3), ``lh`` (N, T, 3), ``obj`` (N, T, C) float: signals (C = 6 here: frame
  xyz, main component xyz; any C >= 1 for real data); values after a trial's end are ignored.
* ``lengths`` (N,) int: valid steps of each trial (1 <= length <= T).
* ``participant`` (N,) int: participant id in [0, P). ``trial`` (N,) int: trial number within
  the participant (optional, default 0..).
* ``labels`` (N, T) int: primitive index into ``primitive_names`` per step, -1 unknown
  (optional; needed only for the window classification experiments).
* ``primitive_names`` (L,) str (optional, default :data:`PRIMITIVES`); ``rate_hz`` scalar.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

__all__ = [
    "RATE_HZ",
    "PRIMITIVES",
    "PRIMITIVE_INDEX",
    "SMALL_OBJECTS",
    "BIG_OBJECTS",
    "PICK_UP",
    "GranularityLevel",
    "LEVELS",
    "LEVEL_ORDER",
    "MocapDataset",
    "MocapSimConfig",
    "simulate",
    "level_labels",
    "holdout_split",
    "subset",
    "save_npz",
    "load_npz",
    "from_trials",
]

RATE_HZ = 80.0

PRIMITIVES: tuple[str, ...] = (
    "idle",
    "reach",
    "pick_up_peg",
    "pick_up_nut",
    "pick_up_screw",
    "pick_up_screwdriver",
    "pick_up_frame",
    "pick_up_main_component",
    "transport",
    "place",
    "attach",
    "screw_in",
    "release",
)
PRIMITIVE_INDEX = {name: i for i, name in enumerate(PRIMITIVES)}
SMALL_OBJECTS = ("peg", "nut", "screw", "screwdriver")
BIG_OBJECTS = ("frame", "main_component")
PICK_UP = {o: PRIMITIVE_INDEX[f"pick_up_{o}"] for o in SMALL_OBJECTS + BIG_OBJECTS}


@dataclasses.dataclass(frozen=True)
class GranularityLevel:
    """One classification experiment of thesis Table 3.1.

    Attributes:
        name: e.g. ``"intermediate_2"``.
        granularity: ``"low"``, ``"intermediate"`` or ``"high"``.
        coarseness: 0 (low, fine-grained) < 1 (intermediate) < 2 (high, coarse-grained).
        classes: for labels 1, 2, ...: the pick-up primitives (names) of that class; label 0 is
            the rest.
        class_names: names of labels 0, 1, ... (``"rest"`` first).
    """

    name: str
    granularity: str
    coarseness: int
    classes: tuple[tuple[str, ...], ...]
    class_names: tuple[str, ...]

    @property
    def n_classes(self) -> int:
        """Number of classes including the rest (2 or 3)."""
        return len(self.classes) + 1


_SMALL = tuple(f"pick_up_{o}" for o in SMALL_OBJECTS)
_BIG = tuple(f"pick_up_{o}" for o in BIG_OBJECTS)
LEVELS: dict[str, GranularityLevel] = {
    lv.name: lv
    for lv in (
        GranularityLevel("low_2", "low", 0, (("pick_up_screw",),), ("rest", "screws")),
        GranularityLevel(
            "low_3", "low", 0, (("pick_up_screw",), ("pick_up_nut",)), ("rest", "screws", "nuts")
        ),
        GranularityLevel("intermediate_2", "intermediate", 1, (_SMALL,), ("rest", "small")),
        GranularityLevel("high_2", "high", 2, (_SMALL + _BIG,), ("rest", "small_and_big")),
        GranularityLevel("high_3", "high", 2, (_SMALL, _BIG), ("rest", "small", "big")),
    )
}
#: Table 3.2 column order.
LEVEL_ORDER = ("low_2", "low_3", "intermediate_2", "high_2", "high_3")


class MocapDataset(struct.PyTreeNode):
    """N trials padded to T steps (NumPy arrays; see the module docstring for the layout).

    Attributes:
        rh, lh: (N, T, 3) hand signals. obj: (N, T, C) object signals.
        lengths: (N,) int valid steps. participant: (N,) int. trial: (N,) int.
        labels: (N, T) int primitive indices (-1 unknown / padding).
        rate_hz: sampling rate. primitive_names: label vocabulary.
    """

    rh: np.ndarray
    lh: np.ndarray
    obj: np.ndarray
    lengths: np.ndarray
    participant: np.ndarray
    trial: np.ndarray
    labels: np.ndarray
    rate_hz: float = struct.field(pytree_node=False, default=RATE_HZ)
    primitive_names: tuple[str, ...] = struct.field(pytree_node=False, default=PRIMITIVES)

    @property
    def num_trials(self) -> int:
        """N."""
        return int(self.rh.shape[0])

    @property
    def num_participants(self) -> int:
        """Number of distinct participant ids."""
        return int(np.unique(self.participant).size)

    @property
    def mask(self) -> np.ndarray:
        """(N, T) bool, True on valid steps."""
        return np.arange(self.rh.shape[1])[None, :] < self.lengths[:, None]

    def groups(self) -> dict[str, np.ndarray]:
        """The three signal groups of Sec 3.4.2: ``{"RH": rh, "LH": lh, "Obj": obj}``."""
        return {"RH": self.rh, "LH": self.lh, "Obj": self.obj}


@dataclasses.dataclass(frozen=True)
class MocapSimConfig:
    """Simulator sizes and noise (defaults: thesis sizes).

    Attributes:
        num_participants: P (thesis 28).
        min_trials, max_trials: trials per participant (thesis 5-10).
        total_trials: total number of trials (thesis 158; None: each participant draws
            uniformly in [min_trials, max_trials]). With a total, every participant gets
            ``min_trials`` and the rest are dealt at random, capped at ``max_trials``.
        time_scale: multiplies every duration (1.25 gives trials of about 1-4 minutes; smaller
            values give short trials for quick runs and tests).
        rate_hz: samples per second.
        tremor_mm: range of the per-participant white-noise level (millimetres).
        drift_cm: amplitude of the slow postural drift (centimetres).
    """

    num_participants: int = 28
    min_trials: int = 5
    max_trials: int = 10
    total_trials: int | None = 158
    time_scale: float = 1.25
    rate_hz: float = RATE_HZ
    tremor_mm: tuple[float, float] = (1.5, 5.0)
    drift_cm: float = 1.5


# --------------------------------------------------------------------------------------------
# segment scripts (host side)

_TABLE_Z = 0.75
_MAIN0 = np.array([0.0, 0.08, 0.85])
_FRAME0 = np.array([-0.38, 0.12, 0.80])
_CLUSTER = np.array([0.36, 0.0, _TABLE_Z + 0.01])
_SPOTS = np.array([[-0.04, -0.04, 0], [0.04, -0.04, 0], [-0.04, 0.04, 0], [0.04, 0.04, 0]])
_RH_REST = np.array([0.22, -0.25, 0.80])
_LH_REST = np.array([-0.22, -0.25, 0.80])
_ATTACH = np.array([0.0, -0.13, 0.04])  # frame position relative to the main component
_GRIP = np.array([0.13, 0.0, 0.03])  # two-hand grip points at +-x of a big object

# motion kinds
_SMOOTH, _DIP, _TWIST, _INSERT = 0, 1, 2, 3
# active hand codes
_RHAND, _LHAND, _BOTH = 0, 1, 2

# base durations in seconds at speed 1 (mean of a log-normal with 25% spread)
_DUR = {
    "reach": 1.0,
    "pick_small": 0.9,
    "pick_tool": 1.2,
    "pick_big": 1.7,
    "transport": 1.3,
    "transport_big": 2.2,
    "place_peg": 1.8,
    "place_nut": 2.6,
    "place_screw": 1.4,
    "place_big": 1.6,
    "attach": 3.5,
    "screw_in": 7.0,
    "release": 1.1,
}


@dataclasses.dataclass
class _Style:
    speed: float
    idle_mean: float
    offset: np.ndarray
    rest: np.ndarray
    layout: np.ndarray
    lift: float
    tremor: float
    twist_hz: float
    twist_amp: float
    pegs_into_frame: bool
    nuts_first: bool
    p_left: float
    hold_main: float
    reposition: float


def _draw_style(rng: np.random.Generator, cfg: MocapSimConfig) -> _Style:
    lo, hi = cfg.tremor_mm
    return _Style(
        speed=float(np.exp(rng.normal(0.0, 0.25))),
        idle_mean=float(rng.uniform(2.5, 7.0)),
        offset=rng.normal(0.0, 0.03, 3) * np.array([1.0, 1.0, 0.5]),
        rest=rng.normal(0.0, 0.04, (2, 3)) * np.array([1.0, 1.0, 0.5]),
        layout=rng.normal(0.0, 0.03, (2, 3)) * np.array([1.0, 1.0, 0.0]),
        lift=float(rng.uniform(0.7, 1.4)),
        tremor=float(rng.uniform(lo, hi)) * 1e-3,
        twist_hz=float(rng.uniform(0.8, 2.0)),
        twist_amp=float(rng.uniform(0.008, 0.02)),
        pegs_into_frame=bool(rng.random() < 0.5),
        nuts_first=bool(rng.random() < 0.3),
        p_left=float(rng.choice([0.0, 0.05, 0.15, 0.4], p=[0.4, 0.3, 0.2, 0.1])),
        hold_main=float(rng.uniform(0.0, 0.8)),
        reposition=float(rng.uniform(0.0, 0.9)),
    )


class _Script:
    """Builds the segment list of one trial, carrying the current way-points."""

    def __init__(self, rng: np.random.Generator, style: _Style, scale: float, rate: float):
        self.rng, self.s, self.scale, self.rate = rng, style, scale, rate
        off = style.offset
        self.rh = _RH_REST + off + style.rest[0] + rng.normal(0, 0.01, 3)
        self.lh = _LH_REST + off + style.rest[1] + rng.normal(0, 0.01, 3)
        self.rh_rest, self.lh_rest = self.rh.copy(), self.lh.copy()
        self.frame = _FRAME0 + off + style.layout[0] + rng.normal(0, 0.015, 3) * [1, 1, 0]
        self.main = _MAIN0 + off + style.layout[1] + rng.normal(0, 0.015, 3) * [1, 1, 0]
        spots = _CLUSTER + off + _SPOTS[rng.permutation(4)] + rng.normal(0, 0.005, (4, 3))
        self.spot = dict(zip(SMALL_OBJECTS, spots, strict=True))
        self.attached = False
        self.start = (self.rh.copy(), self.lh.copy(), self.frame.copy(), self.main.copy())
        self.segs: list[tuple] = []

    def steps(self, seconds: float) -> int:
        return max(1, int(round(seconds * self.scale * self.rate)))

    def dur(self, key: str) -> int:
        base = _DUR[key] / self.s.speed
        return self.steps(base * float(np.exp(self.rng.normal(-0.03, 0.25))))

    def add(self, label: str, steps: int, motion: int = _SMOOTH, hand: int = _RHAND,
            rh=None, lh=None, frame=None, main=None) -> None:
        if rh is not None:
            self.rh = np.asarray(rh, float)
        if lh is not None:
            self.lh = np.asarray(lh, float)
        if main is not None:
            main = np.asarray(main, float)
            if self.attached and frame is None:
                frame = self.frame + (main - self.main)
            self.main = main
        if frame is not None:
            self.frame = np.asarray(frame, float)
        self.segs.append((PRIMITIVE_INDEX[label], steps, motion, hand, self.rh.copy(),
                          self.lh.copy(), self.frame.copy(), self.main.copy()))

    def idle(self) -> None:
        sec = self.rng.exponential(self.s.idle_mean * 0.5) + 0.3 * self.s.idle_mean
        jit = self.rng.normal(0, 0.015, (2, 3))
        self.add("idle", self.steps(sec / self.s.speed), rh=self.rh + jit[0] * 0.5,
                 lh=self.lh + jit[1] * 0.5)

    def _hand_moves(self, hand: int, pos) -> dict:
        return {"rh": pos} if hand == _RHAND else {"lh": pos}

    def small(self, obj: str, dest: np.ndarray, place_key: str) -> None:
        """Pick a small object from its spot and place it at ``dest`` (an absolute point)."""
        hand = _LHAND if self.rng.random() < self.s.p_left else _RHAND
        spot = self.spot[obj]
        lift = 0.06 * self.s.lift
        self.add("reach", self.dur("reach"), hand=hand,
                 **self._hand_moves(hand, spot + [0, 0, 0.07 * self.s.lift]))
        if hand == _RHAND and self.rng.random() < self.s.hold_main:
            # the left hand steadies the main component while the right hand works
            self.lh = self.main + [-_GRIP[0], -0.02, 0.03]
        self.add(f"pick_up_{obj}", self.dur("pick_tool" if obj == "screwdriver" else "pick_small"),
                 _DIP, hand, **self._hand_moves(hand, spot + [0, 0, lift]))
        self.add("transport", self.dur("transport"), hand=hand,
                 **self._hand_moves(hand, dest + [0, 0, 0.05]))
        if obj == "screwdriver":
            return
        self.add("place", self.dur(place_key), _INSERT, hand, **self._hand_moves(hand, dest))
        rest = self.rh_rest if hand == _RHAND else self.lh_rest
        kw = self._hand_moves(hand, rest + self.rng.normal(0, 0.02, 3))
        if hand == _RHAND:
            kw["lh"] = self.lh_rest + self.rng.normal(0, 0.01, 3)
        self.add("release", self.dur("release"), hand=hand, **kw)

    def big(self, obj: str) -> None:
        """Two-handed pick-up of the frame (then attach) or the main component (reposition)."""
        pos = (self.frame if obj == "frame" else self.main).copy()
        up = np.array([0, 0, 0.12 * self.s.lift])
        self.add("reach", self.dur("reach"), hand=_BOTH, rh=pos + _GRIP + [0, 0, 0.04],
                 lh=pos - _GRIP * [1, -1, -1] + [0, 0, 0.04])
        new = {obj if obj == "frame" else "main": pos + up}
        self.add(f"pick_up_{obj}", self.dur("pick_big"), _DIP, _BOTH, rh=pos + _GRIP + up,
                 lh=pos - _GRIP * [1, -1, -1] + up, **new)
        if obj == "frame":
            dest = self.main + _ATTACH
            self.add("transport", self.dur("transport_big"), hand=_BOTH,
                     rh=dest + _GRIP + up, lh=dest - _GRIP * [1, -1, -1] + up, frame=dest + up)
            self.add("attach", self.dur("attach"), _INSERT, _BOTH, rh=dest + _GRIP,
                     lh=dest - _GRIP * [1, -1, -1], frame=dest)
            self.attached = True
        else:
            dest = pos + self.rng.normal(0, 0.04, 3) * [1, 1, 0]  # pos: before the lift
            self.add("transport", self.dur("transport"), hand=_BOTH, rh=dest + _GRIP + up,
                     lh=dest - _GRIP * [1, -1, -1] + up, main=dest + up)
            self.add("place", self.dur("place_big"), _INSERT, _BOTH, rh=dest + _GRIP,
                     lh=dest - _GRIP * [1, -1, -1], main=dest)
        self.add("release", self.dur("release"), hand=_BOTH,
                 rh=self.rh_rest + self.rng.normal(0, 0.02, 3),
                 lh=self.lh_rest + self.rng.normal(0, 0.02, 3))

    def screwdriver(self) -> None:
        holes = [self.frame + [-0.07, -0.02, 0.05], self.frame + [0.07, -0.02, 0.05]]
        self.small("screwdriver", holes[0], "")
        hand = _RHAND
        self.add("screw_in", self.dur("screw_in"), _TWIST, hand, rh=holes[0] + [0, 0, 0.03],
                 lh=self.frame + [-0.15, 0.0, 0.03])
        self.add("transport", self.dur("reach"), hand=hand, rh=holes[1] + [0, 0, 0.05])
        self.add("screw_in", self.dur("screw_in"), _TWIST, hand, rh=holes[1] + [0, 0, 0.03])
        spot = self.spot["screwdriver"]
        self.add("place", self.dur("transport"), hand=hand, rh=spot + [0, 0, 0.04])
        self.add("release", self.dur("release"), hand=hand,
                 rh=self.rh_rest + self.rng.normal(0, 0.02, 3),
                 lh=self.lh_rest + self.rng.normal(0, 0.02, 3))

    def run(self) -> list[tuple]:
        rng, s = self.rng, self.s
        self.idle()
        if rng.random() < s.reposition:
            self.big("main_component")
            self.idle()
        blocks = ["pegs", "nuts"] if not s.nuts_first else ["nuts", "pegs"]
        for block in blocks:
            for side in (0, 1):
                if block == "pegs":
                    target = self.frame if s.pegs_into_frame else self.main
                    dest = target + [(-0.06, 0.06)[side], 0.0, 0.04]
                    self.small("peg", dest, "place_peg")
                else:
                    dest = self.main + [(0.17, -0.17)[side], 0.02, 0.03]
                    self.small("nut", dest, "place_nut")
                self.idle()
        self.big("frame")
        self.idle()
        if rng.random() < 0.5 * s.reposition:
            self.big("main_component")
            self.idle()
        for side in (0, 1):
            self.small("screw", self.frame + [(-0.07, 0.07)[side], -0.02, 0.05], "place_screw")
            self.idle()
        self.screwdriver()
        self.idle()
        return self.segs


def _trial_counts(rng: np.random.Generator, cfg: MocapSimConfig) -> np.ndarray:
    p, lo, hi = cfg.num_participants, cfg.min_trials, cfg.max_trials
    if cfg.total_trials is None:
        return rng.integers(lo, hi + 1, p)
    if not p * lo <= cfg.total_trials <= p * hi:
        raise ValueError(
            f"total_trials={cfg.total_trials} impossible with {p} participants x "
            f"[{lo}, {hi}] trials"
        )
    counts = np.full(p, lo)
    for _ in range(cfg.total_trials - p * lo):
        open_ = np.flatnonzero(counts < hi)
        counts[rng.choice(open_)] += 1
    return counts


_SEG_FIELDS = 8


def _scripts(key: jax.Array, cfg: MocapSimConfig) -> tuple[dict[str, np.ndarray], list[_Style]]:
    """Draws styles and the segment scripts of every trial; returns padded segment arrays."""
    rng = _rng(key)
    counts = _trial_counts(rng, cfg)
    styles = [_draw_style(rng, cfg) for _ in range(cfg.num_participants)]
    trials, part, num = [], [], []
    for p, c in enumerate(counts):
        for t in range(int(c)):
            # practice: later trials of a participant are faster
            st = dataclasses.replace(styles[p], speed=styles[p].speed * (1.0 + 0.04 * t))
            sc = _Script(rng, st, cfg.time_scale, cfg.rate_hz)
            trials.append((sc.start, sc.run()))
            part.append(p)
            num.append(t)
    n = len(trials)
    smax = max(len(s) for _, s in trials)
    out = {
        "label": np.zeros((n, smax), np.int32),
        "steps": np.zeros((n, smax), np.int32),
        "motion": np.zeros((n, smax), np.int32),
        "hand": np.zeros((n, smax), np.int32),
        "way": np.zeros((n, smax + 1, 4, 3), np.float32),  # start way-point + segment ends
    }
    for i, (start, segs) in enumerate(trials):
        out["way"][i, 0] = np.stack(start)
        for j, (lab, steps, motion, hand, rh, lh, fr, mc) in enumerate(segs):
            out["label"][i, j], out["steps"][i, j] = lab, steps
            out["motion"][i, j], out["hand"][i, j] = motion, hand
            out["way"][i, j + 1] = np.stack([rh, lh, fr, mc])
        out["way"][i, len(segs) + 1 :] = out["way"][i, len(segs)]
    out["participant"] = np.asarray(part, np.int32)
    out["trial"] = np.asarray(num, np.int32)
    out["tremor"] = np.asarray([styles[p].tremor for p in part], np.float32)
    out["twist"] = np.asarray([[styles[p].twist_hz, styles[p].twist_amp] for p in part],
                              np.float32)
    return out, styles


# --------------------------------------------------------------------------------------------
# rendering (jitted, vmapped over trials)


def _min_jerk(tau: jax.Array) -> jax.Array:
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau)


def _rng(key: jax.Array) -> np.random.Generator:
    """NumPy generator seeded by a JAX key (typed or raw uint32)."""
    raw = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
    return np.random.default_rng(np.asarray(raw, dtype=np.uint32).ravel().tolist())


_NUM_DRIFT = 4  # drift sinusoids per channel


@partial(jax.jit, static_argnames=("num_steps", "rate_hz"))
def _render(scr: dict[str, jax.Array], white: jax.Array, u: jax.Array, drift_m: float,
            num_steps: int, rate_hz: float) -> tuple[jax.Array, jax.Array]:
    """Per-step signals (N, T, 4, 3) [rh, lh, frame, main] and labels (N, T).

    ``white`` (N, T, 12) standard normal and ``u`` (N, 12, 4, 3) uniform noise are drawn on
    the host (NumPy, seeded by the key): compiling ``jax.random.normal`` for this size takes
    longer than the whole rendering.
    """
    n, smax = scr["steps"].shape
    t = jnp.arange(num_steps)
    nd = _NUM_DRIFT

    def one(steps, label, motion, hand, way, tremor, twist, w, uu):
        ends = jnp.cumsum(steps)
        starts = ends - steps
        seg = jnp.minimum(jnp.searchsorted(ends, t, side="right"), smax - 1)
        tau = jnp.clip((t - starts[seg]) / jnp.maximum(steps[seg], 1), 0.0, 1.0)
        a, b = way[seg], way[seg + 1]  # (T, 4, 3)
        pos = a + (b - a) * _min_jerk(tau)[:, None, None]
        mot, hnd = motion[seg], hand[seg]
        on_rh = (hnd == _RHAND) | (hnd == _BOTH)
        on_lh = (hnd == _LHAND) | (hnd == _BOTH)
        hands = jnp.stack([on_rh, on_lh], -1).astype(pos.dtype)  # (T, 2)
        bump = jnp.sin(jnp.pi * tau)
        dip = jnp.where(mot == _DIP, -0.05 * bump, 0.0)
        push = jnp.where(mot == _INSERT, -0.012 * jnp.sin(2 * jnp.pi * 2.0 * tau) * bump, 0.0)
        phase = 2 * jnp.pi * twist[0] * t / rate_hz
        tw = jnp.where(mot == _TWIST, twist[1] * bump, 0.0)
        twist_xy = jnp.stack([tw * jnp.cos(phase), tw * jnp.sin(phase),
                              0.3 * tw * jnp.sin(2 * phase)], -1)  # (T, 3)
        z_move = (dip + push)[:, None] * jnp.array([0.0, 0.0, 1.0])
        hand_move = (z_move + twist_xy)[:, None, :] * hands[..., None]  # (T, 2, 3)
        pos = pos.at[:, :2].add(hand_move)
        # slow drift: sum of sinusoids 0.03-0.4 Hz per channel; object drift 5x smaller
        freq = 0.03 + 0.37 * uu[..., 0]
        ph = 2 * jnp.pi * uu[..., 1]
        amp = drift_m * (0.5 + uu[..., 2]) / nd
        tt = t[:, None, None] / rate_hz
        drift = jnp.einsum("tcd->tc", amp[None] * jnp.sin(2 * jnp.pi * freq[None] * tt + ph))
        scale = jnp.array([1.0] * 6 + [0.2] * 6)
        noise = (drift * scale + w * tremor * jnp.array([1.0] * 6 + [0.3] * 6)).reshape(-1, 4, 3)
        lab = jnp.where(t < ends[-1], label[seg], -1)
        return pos + noise, lab

    return jax.vmap(one)(scr["steps"], scr["label"], scr["motion"], scr["hand"], scr["way"],
                         scr["tremor"], scr["twist"], white, u)


def simulate(key: jax.Array | int, config: MocapSimConfig | None = None, **overrides: Any
             ) -> MocapDataset:
    """Simulates the motion-capture data set (thesis Sec 3.3-3.4.1).

    Args:
        key: a ``jax.random`` key (or an int seed). The same key gives the same data set.
        config: :class:`MocapSimConfig` (default: thesis sizes); ``overrides`` replace fields,
            e.g. ``simulate(0, num_participants=4, total_trials=None, time_scale=0.3)``.

    Returns:
        :class:`MocapDataset` with N trials padded to the longest trial, rounded up to a
        multiple of 400 steps; ``obj`` has 6 channels (frame xyz, main component xyz).
    """
    cfg = dataclasses.replace(config or MocapSimConfig(), **overrides)
    if cfg.num_participants < 1 or cfg.min_trials < 1 or cfg.max_trials < cfg.min_trials:
        raise ValueError(f"invalid simulator sizes: {cfg}")
    if not cfg.time_scale > 0 or not cfg.rate_hz > 0:
        raise ValueError("time_scale and rate_hz must be > 0")
    if isinstance(key, int | np.integer):
        key = jax.random.key(int(key))
    k_script, k_render = jax.random.split(key)
    scr, _ = _scripts(k_script, cfg)
    lengths = scr["steps"].sum(1)
    num_steps = int(-(-int(lengths.max()) // 400) * 400)
    dev = {k: jnp.asarray(v) for k, v in scr.items() if k not in ("participant", "trial")}
    rng = _rng(k_render)
    n = lengths.shape[0]
    white = rng.standard_normal((n, num_steps, 12), dtype=np.float32)
    u = rng.random((n, 12, _NUM_DRIFT, 3), dtype=np.float32)
    sig, lab = _render(dev, white, u, float(cfg.drift_cm) * 0.01, num_steps, float(cfg.rate_hz))
    sig = np.asarray(sig, np.float32)
    mask = np.arange(num_steps)[None, :] < lengths[:, None]
    sig = np.where(mask[..., None, None], sig, 0.0).astype(np.float32)
    return MocapDataset(
        rh=sig[:, :, 0], lh=sig[:, :, 1], obj=sig[:, :, 2:].reshape(sig.shape[0], num_steps, 6),
        lengths=lengths.astype(np.int32), participant=scr["participant"], trial=scr["trial"],
        labels=np.asarray(lab, np.int32), rate_hz=float(cfg.rate_hz),
    )


# --------------------------------------------------------------------------------------------
# labels, splits, I/O


def level_labels(labels: np.ndarray, level: str | GranularityLevel,
                 primitive_names: Sequence[str] = PRIMITIVES) -> np.ndarray:
    """Per-step class labels of a granularity level (Table 3.1).

    Args:
        labels: (...,) int primitive indices (-1 unknown).
        level: a key of :data:`LEVELS` or a :class:`GranularityLevel`.
        primitive_names: the vocabulary ``labels`` index into.

    Returns:
        (...,) int: 1, 2 for the level's pick-up classes, 0 for the rest, -1 where unknown.
    """
    lv = _level(level)
    labels = np.asarray(labels)
    table = np.zeros(len(primitive_names), np.int32)
    for c, names in enumerate(lv.classes, start=1):
        for name in names:
            if name not in primitive_names:
                raise ValueError(f"primitive {name!r} of level {lv.name} not in the vocabulary")
            table[list(primitive_names).index(name)] = c
    if labels.size and (labels.max() >= len(primitive_names) or labels.min() < -1):
        raise ValueError("labels must index primitive_names (or be -1)")
    return np.where(labels >= 0, table[np.clip(labels, 0, None)], -1)


def _level(level: str | GranularityLevel) -> GranularityLevel:
    if isinstance(level, GranularityLevel):
        return level
    if level not in LEVELS:
        raise ValueError(f"unknown granularity level {level!r}; known: {sorted(LEVELS)}")
    return LEVELS[level]


def holdout_split(participant: np.ndarray, key: jax.Array | int) -> tuple[np.ndarray, np.ndarray]:
    """One held-out trial per participant, chosen at random (Sec 3.4.1).

    Args:
        participant: (N,) participant id of each trial.
        key: ``jax.random`` key or int seed.

    Returns:
        ``(train_idx, test_idx)`` sorted trial indices; test has one trial per participant
        (a participant with a single trial goes to the test set only).
    """
    participant = np.asarray(participant)
    if participant.ndim != 1 or participant.size == 0:
        raise ValueError("participant must be a non-empty 1-D array")
    if isinstance(key, int | np.integer):
        key = jax.random.key(int(key))
    u = np.asarray(jax.random.uniform(key, participant.shape))
    test = []
    for p in np.unique(participant):
        idx = np.flatnonzero(participant == p)
        test.append(idx[np.argmin(u[idx])])
    test = np.sort(np.asarray(test))
    train = np.setdiff1d(np.arange(participant.size), test)
    return train, test


def subset(data: MocapDataset, idx: np.ndarray) -> MocapDataset:
    """The trials ``idx`` of a data set (padding trimmed to a multiple of 400 steps)."""
    idx = np.asarray(idx)
    t = int(-(-int(data.lengths[idx].max()) // 400) * 400) if idx.size else 0
    t = min(t, data.rh.shape[1]) if t else data.rh.shape[1]
    return data.replace(rh=data.rh[idx, :t], lh=data.lh[idx, :t], obj=data.obj[idx, :t],
                        lengths=data.lengths[idx], participant=data.participant[idx],
                        trial=data.trial[idx], labels=data.labels[idx, :t])


def save_npz(path: str | Path, data: MocapDataset) -> Path:
    """Writes ``data`` in the documented NPZ layout (module docstring)."""
    path = Path(path)
    np.savez_compressed(
        path, rh=data.rh, lh=data.lh, obj=data.obj, lengths=data.lengths,
        participant=data.participant, trial=data.trial, labels=data.labels,
        rate_hz=np.float64(data.rate_hz), primitive_names=np.asarray(data.primitive_names),
    )
    return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def _validate(rh, lh, obj, lengths, participant, trial, labels, names) -> None:
    n, t = rh.shape[:2]
    for name, a, c in (("rh", rh, 3), ("lh", lh, 3)):
        if a.ndim != 3 or a.shape[2] != c:
            raise ValueError(f"{name} must have shape (N, T, 3), got {a.shape}")
    if obj.ndim != 3 or obj.shape[:2] != (n, t) or obj.shape[2] < 1:
        raise ValueError(f"obj must have shape (N, T, C) = ({n}, {t}, C), got {obj.shape}")
    if lh.shape != rh.shape:
        raise ValueError(f"lh shape {lh.shape} differs from rh shape {rh.shape}")
    if lengths.shape != (n,) or participant.shape != (n,) or trial.shape != (n,):
        raise ValueError("lengths, participant and trial must have shape (N,)")
    if np.any(lengths < 1) or np.any(lengths > t):
        raise ValueError(f"lengths must lie in [1, T={t}]")
    if np.any(participant < 0):
        raise ValueError("participant ids must be >= 0")
    if labels.shape != (n, t):
        raise ValueError(f"labels must have shape (N, T) = ({n}, {t}), got {labels.shape}")
    if labels.size and (labels.min() < -1 or labels.max() >= len(names)):
        raise ValueError("labels must be -1 or index primitive_names")
    mask = np.arange(t)[None, :] < lengths[:, None]
    for name, a in (("rh", rh), ("lh", lh), ("obj", obj)):
        if not np.all(np.isfinite(a[mask])):
            raise ValueError(f"{name} contains NaN or inf at valid steps")


def load_npz(path: str | Path) -> MocapDataset:
    """Reads a data set in the documented NPZ layout (module docstring), with validation."""
    with np.load(Path(path), allow_pickle=False) as z:
        missing = {"rh", "lh", "obj", "lengths", "participant"} - set(z.files)
        if missing:
            raise ValueError(f"{path}: missing arrays {sorted(missing)}")
        rh, lh, obj = (np.asarray(z[k], np.float32) for k in ("rh", "lh", "obj"))
        n, t = rh.shape[:2]
        lengths = np.asarray(z["lengths"], np.int32)
        participant = np.asarray(z["participant"], np.int32)
        trial = np.asarray(z["trial"], np.int32) if "trial" in z.files else np.arange(n,
                                                                                    dtype=np.int32)
        labels = np.asarray(z["labels"], np.int32) if "labels" in z.files else np.full((n, t), -1,
                                                                                      np.int32)
        names = tuple(str(s) for s in z["primitive_names"]) if "primitive_names" in z.files \
            else PRIMITIVES
        rate = float(z["rate_hz"]) if "rate_hz" in z.files else RATE_HZ
    _validate(rh, lh, obj, lengths, participant, trial, labels, names)
    return MocapDataset(rh, lh, obj, lengths, participant, trial, labels, rate, names)


def from_trials(
    rh: Sequence[np.ndarray],
    lh: Sequence[np.ndarray],
    obj: Sequence[np.ndarray],
    participant: Sequence[int],
    labels: Sequence[np.ndarray] | None = None,
    *,
    rate_hz: float = RATE_HZ,
    primitive_names: Sequence[str] = PRIMITIVES,
) -> MocapDataset:
    """Builds a data set from per-trial arrays of different lengths (e.g. read from CSV).

    Args:
        rh, lh: per trial (T_n, 3) arrays. obj: per trial (T_n, C) arrays.
        participant: participant id per trial.
        labels: optional per trial (T_n,) primitive indices.

    Returns:
        :class:`MocapDataset` padded (with the last value) to a multiple of 400 steps.
    """
    n = len(rh)
    if not (len(lh) == len(obj) == len(participant) == n) or n == 0:
        raise ValueError("rh, lh, obj and participant must be non-empty and of equal length")
    lengths = np.asarray([len(a) for a in rh], np.int32)
    t = int(-(-int(lengths.max()) // 400) * 400)

    def pad(seq, fill_last=True):
        out = []
        for a, ln in zip(seq, lengths, strict=True):
            a = np.asarray(a)
            if len(a) != ln:
                raise ValueError("all signals of a trial must have the same length")
            tail = np.repeat(a[-1:], t - ln, 0) if fill_last else np.full((t - ln, *a.shape[1:]),
                                                                          -1, a.dtype)
            out.append(np.concatenate([a, tail], 0))
        return np.stack(out)

    part = np.asarray(participant, np.int32)
    trial = np.zeros(n, np.int32)
    for p in np.unique(part):
        trial[part == p] = np.arange(int((part == p).sum()))
    lab = pad(labels, fill_last=False).astype(np.int32) if labels is not None else np.full(
        (n, t), -1, np.int32)
    data = MocapDataset(pad(rh).astype(np.float32), pad(lh).astype(np.float32),
                        pad(obj).astype(np.float32), lengths, part, trial, lab, float(rate_hz),
                        tuple(primitive_names))
    _validate(data.rh, data.lh, data.obj, lengths, part, trial, lab, data.primitive_names)
    return data
