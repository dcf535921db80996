"""Seeded motion-capture simulator of the partial IKEA-chair assembly (thesis Sec 3.3-3.4.1).

The thesis's PhaseSpace recordings are not public. This module simulates them: for every
trial, the (x, y, z) signal of the right hand (RH) and the left hand (LH) -- each the average
of the eight glove markers in the thesis -- and of the two tracked rigid bodies, the frame and
the main component (Obj, 6 channels), in metres, plus a ground-truth primitive label per step.
Real recordings are loaded with :func:`~hrcjax.primitives.mocap.dataset.load_npz` /
:func:`~hrcjax.primitives.mocap.dataset.from_trials` (:mod:`hrcjax.primitives.mocap.dataset`);
nothing is downloaded.

Task (Sec 3.3): (i) both pegs into the frame or the main component (a participant's choice),
(ii) both nuts into the sides of the main component, (iii) attach the frame onto the main
component, (iv) both screws into the frame's holes, (v) twist the screws in with the
screwdriver. Small objects (pegs, nuts, screws, screwdriver) lie in a cluster to the
participant's right, at spots permuted at random in every trial (so where the hand goes does
not tell which small object it takes); the frame lies to the left, the main component in the
middle. Small objects are not tracked (as in the thesis): their pick-ups only show in the hand
signals, while big-object pick-ups move both hands and the object signal.

Every action is a chain of segments with a primitive label
(:data:`~hrcjax.primitives.mocap.dataset.PRIMITIVES`): ``idle``, ``reach``,
``pick_up_<object>``, ``transport``, ``place``, ``attach``, ``screw_in``, ``release``. Hands and
objects move between segment way-points with minimum-jerk profiles; pick-ups add a grasp dip,
``screw_in`` a wrist-twist oscillation, and every signal gets participant-specific tremor (white
noise) and slow postural drift (random sinusoids).

Participants (28 by default) have their own style, drawn once from the seed: speed, idle
habit, seating offset, resting posture of each hand, where the frame and the main component
stand in their session, lift height, tremor, twist rhythm, whether pegs go into the frame or the
main component, nuts before or after pegs, how often the left hand picks small objects, whether
the left hand steadies the main component, whether they reposition the main component. Each
performs 5-10 trials (158 in all by default, as in the thesis); trials get faster with practice.

Timing: the simulator runs at :data:`~hrcjax.primitives.mocap.dataset.RATE_HZ` = 80 Hz, so a
400-step window lasts 5 s (the thesis's "approximately 5 seconds"; its "1.25 Hz" cannot be
reconciled with 400-step windows of 5 s and ~25 windows per 2'10" trial, which imply about
77 Hz). Trials last about 1 to 4 minutes (thesis: 57 s to 4'21", mean 2'10").

Implementation: the segment script of a trial (a few dozen segments) and the raw noise arrays
are drawn on the host from a NumPy generator seeded by the JAX key (so a key fixes the data
set); the per-step rendering of all trials (segment lookup, minimum-jerk interpolation, dips,
twists, tremor and drift) is one jitted, vmapped call over trials padded to a common length.
The default 158-trial simulation takes about 5-10 s on 2 cores.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.primitives.mocap.dataset import (
    PRIMITIVE_INDEX,
    RATE_HZ,
    SMALL_OBJECTS,
    MocapDataset,
)

__all__ = ["MocapSimConfig", "draw_scripts", "host_rng", "simulate", "trial_counts"]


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


def trial_counts(rng: np.random.Generator, cfg: MocapSimConfig) -> np.ndarray:
    """(P,) trials of each participant, drawn from ``rng``: uniform in [min_trials,
    max_trials] without ``total_trials``; with it, ``min_trials`` each and the rest dealt one
    at a time to random participants below ``max_trials`` (ValueError when impossible)."""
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


def draw_scripts(key: jax.Array, cfg: MocapSimConfig
                 ) -> tuple[dict[str, np.ndarray], list[_Style]]:
    """Draws styles and the segment scripts of every trial; returns padded segment arrays.

    Returns ``(scripts, styles)``: ``scripts`` holds, for N trials of at most S segments,
    ``label``, ``steps``, ``motion``, ``hand`` (N, S) int32 (``steps.sum(1)`` are the trial
    lengths), ``way`` (N, S + 1, 4, 3) float32 way-points, ``participant`` and ``trial`` (N,)
    int32, ``tremor`` (N,) and ``twist`` (N, 2) float32; ``styles`` one per participant.
    """
    rng = host_rng(key)
    counts = trial_counts(rng, cfg)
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


def host_rng(key: jax.Array) -> np.random.Generator:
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
    scr, _ = draw_scripts(k_script, cfg)
    lengths = scr["steps"].sum(1)
    num_steps = int(-(-int(lengths.max()) // 400) * 400)
    dev = {k: jnp.asarray(v) for k, v in scr.items() if k not in ("participant", "trial")}
    rng = host_rng(k_render)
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

