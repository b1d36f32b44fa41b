"""Realism of quadruped motion measured against published biomechanics (``kirin eval realism``).

Everything here is computed from joint positions (forward kinematics of any clip: generated, from a dataset, or a
BVH of any skeleton retargeted through a bone map), never from what made the clip: no caption, gait label or
synthesiser parameter is read, so the same measures judge our data, our model and anyone's mocap. The reference bands
and their sources live in :mod:`kirin_core.eval.reference`.

Per stride (between two touch-downs of the left hind, the reference limb of Hildebrand's gait diagrams): period,
speed, Froude number ``v²/(g h)``, relative stride length ``λ/h``, dimensionless frequency ``f·√(h/g)``, each limb's
duty factor and footfall phase, and the nearest footfall pattern (lead-free: both mirror images are tried). Per clip:
spine flexion/extension and lateral bending ranges (lumbar line against thoracic line), head height relative to the
withers, tail pitch and yaw ranges, heading change, turn rate, radius and lateral acceleration, signed forward speed,
hip and withers heights relative to standing and the time a sit or lie-down takes, the deepest paw under the floor,
still paws hovering, and jerk. Clips are resampled to :data:`ANALYSIS_FPS` first so that short stances (a gallop's
two frames at 20 fps) are timed finer than one source frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..body.legs import LEG_TOPS, PAWS, leg_height
from ..body.skeleton import JOINT_INDEX
from ..motion.clip import MotionClip
from . import reference as ref

ANALYSIS_FPS = 100.0
LIMBS = ("LF", "RF", "LH", "RH")
_J = JOINT_INDEX
CONTACT_HEIGHT = 0.02        # body lengths above the paw's own ground level
# body lengths/s, plus half the body's speed: excludes only swinging paws. A stance paw that slides still bears the
# weight and times the gait (skating is measured apart, eval.metrics): at 0.15 bl/s the artists' Quaternius walks,
# whose retargeted stance paws slide, read as "irregular" with duty 0.33–0.44; at 1.0 as lateral-sequence walks
# (duty 0.59–0.69), while the duty of our synthesiser's stance plans is still matched (mean error 0.035).
CONTACT_SPEED = 1.0
MIN_STRIDE_S, MAX_STRIDE_S = 0.15, 3.0
MOVING_FROUDE = 0.01         # a stride counts as locomotion above this Froude number


@dataclass
class Stride:
    start: float                 # s
    period: float                # s
    speed: float                 # m/s along the path
    froude: float
    relative_stride: float       # λ/h
    dimensionless_frequency: float
    duty: np.ndarray             # (4,) LF RF LH RH
    phases: np.ndarray           # (4,) touch-down phase after LH (NaN: the limb did not touch down)
    pattern: str                 # nearest footfall pattern
    pattern_error: float         # largest limb distance to it (stride fractions)


@dataclass
class ClipRealism:
    name: str
    duration: float
    leg_length: float
    body_length: float
    strides: list[Stride] = field(default_factory=list)
    spine_flexion: float = float("nan")        # degrees, median per-stride range (whole clip if no strides)
    spine_lateral: float = float("nan")
    head_vertical: float = float("nan")        # body lengths, range of head height above the withers
    tail_pitch: float = float("nan")           # degrees
    tail_yaw: float = float("nan")
    heading_change: float = 0.0                # degrees, net (+ = to the animal's left)
    turn_rate: float = 0.0                     # degrees/s, median |ω| over moving frames
    turn_radius: float = float("inf")          # body lengths, median over turning frames
    lateral_acceleration: float = 0.0          # g, 95th percentile over moving frames
    forward_speed: float = 0.0                 # m/s, mean signed speed along the body axis (< 0: backwards)
    hip_low: float = 1.0                       # lowest hip height / standing (5th percentile)
    withers_low: float = 1.0
    hip_start: float = 1.0                     # first 0.25 s
    transition: float = float("nan")           # seconds from standing to the low posture; NaN if it never stood
    under_floor: float = 0.0                   # body lengths, deepest joint below z = 0 (0 if none)
    hover: float = 0.0                         # fraction of still paw-frames held off the ground
    jerk: float = 0.0                          # body lengths/s³, mean joint jerk
    speed: float = 0.0                         # m/s, mean planar speed of the root
    froude_mean: float = 0.0                   # of the mean speed
    airborne: float = 0.0                      # s, longest run with every paw off the ground and the body raised
    mouth_low: float = 1.0                     # lowest mouth height / standing (5th percentile)
    head_yaw: float = 0.0                      # degrees, range of the head's heading relative to the body's
    withers_high: float = 1.0                  # highest withers height / standing (95th percentile)
    front_lift: float = 0.0                    # s, longest run with both front paws up and the hind paws down
    hind_lift: float = 0.0                     # s, longest run with one hind paw held up
    bow: float = 0.0                           # s, longest run with the withers low and the hips up
    shake: float = 0.0                         # degrees, largest trunk-roll range in a second with ≥ 4 reversals

    def stride_median(self, attr: str) -> float:
        vals = [getattr(s, attr) for s in self.strides]
        return float(np.median(vals)) if vals else float("nan")

    @property
    def gait(self) -> str:
        """The most common footfall pattern over the strides ('stand' if none)."""
        if not self.strides:
            return "stand"
        names, counts = np.unique([s.pattern for s in self.strides], return_counts=True)
        return str(names[np.argmax(counts)])

    def duty(self) -> float:
        return float(np.median([s.duty.mean() for s in self.strides])) if self.strides else float("nan")

    def phases(self) -> np.ndarray:
        if not self.strides:
            return np.full(4, np.nan)
        ph = np.stack([s.phases for s in self.strides])
        return np.array([_circular_median(ph[:, k]) for k in range(4)])


# ---- geometry -------------------------------------------------------------------------------------------------
def _body_axes(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the horizontal forward unit vector (hips → withers) and left unit vector."""
    f = pos[:, _J["spine3"]] - pos[:, _J["root"]]
    f[:, 2] = 0.0
    f /= np.maximum(np.linalg.norm(f, axis=-1, keepdims=True), 1e-9)
    left = np.stack([-f[:, 1], f[:, 0], np.zeros(len(f))], axis=-1)     # z × f
    return f, left


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) < 3:
        return x
    n = min(n, len(x))
    k = np.ones(n) / n
    pad = np.pad(x, ((n // 2, n - 1 - n // 2),) + ((0, 0),) * (x.ndim - 1), mode="edge")
    if x.ndim == 1:
        return np.convolve(pad, k, mode="valid")
    return np.stack([np.convolve(pad[:, i], k, mode="valid") for i in range(x.shape[1])], axis=1)


def _circ(a: np.ndarray) -> np.ndarray:
    """Distance on the unit circle of stride fractions (0 … 0.5)."""
    d = np.mod(a, 1.0)
    return np.minimum(d, 1.0 - d)


def _circular_median(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    if not x.size:
        return float("nan")
    ang = 2 * np.pi * x
    mean = np.arctan2(np.sin(ang).mean(), np.cos(ang).mean())
    return float(np.mod(mean / (2 * np.pi), 1.0))


def mirror_phases(phases: np.ndarray) -> np.ndarray:
    """The same footfalls seen with the other lead: left and right swapped, re-referenced to the (new) left hind."""
    m = np.asarray(phases, dtype=np.float64)[[1, 0, 3, 2]]
    return np.mod(m - m[2], 1.0)


def pattern_error(phases: np.ndarray, pattern: str) -> float:
    """Largest limb distance (stride fractions) of measured phases to a reference pattern, best of both leads."""
    refp = np.array(ref.FOOTFALL[pattern])
    errs = []
    for ph in (np.asarray(phases, dtype=np.float64), mirror_phases(phases)):
        if np.any(~np.isfinite(ph)):
            return float("nan")
        errs.append(float(np.max(_circ(ph - refp))))
    return min(errs)


def nearest_pattern(phases: np.ndarray, duty: float) -> tuple[str, float]:
    """The footfall pattern closest to measured phases (walk needs a duty factor above 0.5, Hildebrand's rule)."""
    best, err = "irregular", float("inf")
    for name in ref.FOOTFALL:
        e = pattern_error(phases, name)
        if not np.isfinite(e):
            continue
        if name == "walk" and duty <= 0.5:
            e += 0.05
        if e < err:
            best, err = name, e
    return best, err


def contacts(pos: np.ndarray, fps: float, body_length: float, body_speed: np.ndarray) -> np.ndarray:
    """(4, T) paw contacts: within :data:`CONTACT_HEIGHT` of the paw's own ground level and nearly still."""
    z = pos[:, PAWS, 2]
    ground = np.percentile(z, 5, axis=0)
    vel = np.gradient(pos[:, PAWS, :2], 1.0 / fps, axis=0)
    speed = np.linalg.norm(vel, axis=-1)
    low = z - ground < CONTACT_HEIGHT * body_length
    still = speed < CONTACT_SPEED * body_length + 0.5 * body_speed[:, None]
    return (low & still).T


def _rises(c: np.ndarray) -> np.ndarray:
    return np.flatnonzero(c[1:] & ~c[:-1]) + 1


def _sagittal_angles(pos: np.ndarray, fwd: np.ndarray, left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spine flexion (sagittal) and lateral bending (horizontal), degrees: the thoracic line (spine2 → Neck) against
    the lumbar line (root → spine), positive = dorsal extension / bending to the left."""
    a = pos[:, _J["spine"]] - pos[:, _J["root"]]
    b = pos[:, _J["Neck"]] - pos[:, _J["spine2"]]
    up = np.array([0.0, 0.0, 1.0])

    def pitch(v):
        return np.degrees(np.arctan2(v @ up, np.einsum("ti,ti->t", v, fwd)))

    def yaw(v):
        return np.degrees(np.arctan2(np.einsum("ti,ti->t", v, left), np.einsum("ti,ti->t", v, fwd)))
    return pitch(b) - pitch(a), yaw(b) - yaw(a)


def _range(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, 98) - np.percentile(x, 2)) if x.size > 2 else float("nan")


def analyse(clip: MotionClip, name: str = "") -> ClipRealism:
    """Measure one clip (any skeleton retargeted onto the 35 joints)."""
    if clip.fps < ANALYSIS_FPS - 1e-6:
        from ..motion.resample import resample
        c = resample(clip, ANALYSIS_FPS)
    else:
        c = clip
    fps = c.fps
    pos = c.joint_positions()
    bl = clip.body_length()
    h = max(leg_height(clip.rest_joints), 1e-3)
    n = len(pos)
    out = ClipRealism(name=name or clip.name, duration=clip.duration, leg_length=h, body_length=bl)
    fwd, left = _body_axes(pos)
    root = pos[:, _J["root"]]
    vel = np.gradient(_smooth(root[:, :2], int(0.2 * fps)), 1.0 / fps, axis=0) if n > 1 else np.zeros((n, 2))
    speed = np.linalg.norm(vel, axis=-1)
    cont = contacts(pos, fps, bl, speed)

    # strides between left-hind touch-downs
    rises = [_rises(cont[k]) for k in range(4)]
    td = rises[2]
    step = np.concatenate([[0.0], np.linalg.norm(np.diff(_smooth(root[:, :2], int(0.1 * fps)), axis=0), axis=-1)])
    for a, b in zip(td[:-1], td[1:]):
        period = (b - a) / fps
        if not MIN_STRIDE_S <= period <= MAX_STRIDE_S:
            continue
        v = float(step[a + 1:b + 1].sum() / period)
        fr = v * v / (ref.GRAVITY * h)
        if fr < MOVING_FROUDE:
            continue
        ph = np.full(4, np.nan)
        for k in range(4):                       # the limb's first touch-down in [a, b); one just before a shows as
            r = rises[k][(rises[k] >= a) & (rises[k] < b)]          # a phase near 1, which is near 0 on the circle
            if r.size:
                ph[k] = (r[0] - a) / (b - a)
        duty = cont[:, a:b].mean(axis=1)
        pat, err = nearest_pattern(ph, float(duty.mean()))
        out.strides.append(Stride(start=a / fps, period=period, speed=v, froude=fr,
                                  relative_stride=v * period / h,
                                  dimensionless_frequency=(1.0 / period) * np.sqrt(h / ref.GRAVITY),
                                  duty=duty, phases=ph, pattern=pat, pattern_error=err))

    # trunk, head, tail
    flex, lat = _sagittal_angles(pos, fwd, left)
    head = (pos[:, _J["Head"], 2] - pos[:, _J["spine3"], 2]) / bl
    tail = pos[:, _J["Tail5"]] - pos[:, _J["Tail1"]]
    back = -fwd
    tail_pitch = np.degrees(np.arctan2(tail[:, 2], np.einsum("ti,ti->t", tail, back)))
    tail_yaw = np.degrees(np.arctan2(np.einsum("ti,ti->t", tail, left), np.einsum("ti,ti->t", tail, back)))
    if out.strides:
        per = []
        for s in out.strides:
            sl = slice(int(round(s.start * fps)), int(round((s.start + s.period) * fps)) + 1)
            per.append([np.ptp(flex[sl]), np.ptp(lat[sl]), np.ptp(head[sl])])
        out.spine_flexion, out.spine_lateral, out.head_vertical = (float(v) for v in np.median(per, axis=0))
    else:
        out.spine_flexion, out.spine_lateral, out.head_vertical = _range(flex), _range(lat), _range(head)
    out.tail_pitch, out.tail_yaw = _range(tail_pitch), _range(tail_yaw)

    # heading, turning, speed
    psi = np.unwrap(np.arctan2(fwd[:, 0], -fwd[:, 1]))     # 0 facing −Y, + = turned to the animal's left
    out.heading_change = float(np.degrees(psi[-1] - psi[0]))
    omega = np.gradient(_smooth(psi, int(0.25 * fps)), 1.0 / fps) if n > 1 else np.zeros(n)
    moving = speed > 0.1 * np.sqrt(ref.GRAVITY * h)
    if moving.any():
        out.turn_rate = float(np.degrees(np.median(np.abs(omega[moving]))))
        out.lateral_acceleration = float(np.percentile(speed[moving] * np.abs(omega[moving]), 95) / ref.GRAVITY)
        turning = moving & (np.abs(omega) > np.radians(5.0))
        if turning.any():
            out.turn_radius = float(np.median(speed[turning] / np.abs(omega[turning])) / bl)
    out.forward_speed = float(np.mean(np.einsum("ti,ti->t", np.pad(vel, ((0, 0), (0, 1))), fwd))) if n else 0.0

    # postures
    rest = clip.rest_joints
    hip_rest = rest[LEG_TOPS[2:], 2].mean()
    withers_rest = rest[_J["spine3"], 2]
    hip = pos[:, LEG_TOPS[2:], 2].mean(axis=1) / max(hip_rest, 1e-6)
    withers = pos[:, _J["spine3"], 2] / max(withers_rest, 1e-6)
    out.hip_low = float(np.percentile(hip, 5))
    out.withers_low = float(np.percentile(withers, 5))
    out.hip_start = float(np.mean(hip[: max(int(0.25 * fps), 1)]))
    low_level = float(hip.min())
    if low_level < 0.7:
        down = np.flatnonzero(hip <= low_level + 0.15 * (1.0 - low_level))[0]
        up = np.flatnonzero(hip[:down + 1] >= 0.85)
        out.transition = float((down - up[-1]) / fps) if up.size else float("nan")

    # artefacts
    out.under_floor = float(max(-pos[..., 2].min(), 0.0) / bl)
    paw_speed = np.linalg.norm(np.gradient(pos[:, PAWS], 1.0 / fps, axis=0), axis=-1)
    lift = (pos[:, PAWS, 2] - np.maximum(rest[PAWS, 2], 0.0)) / bl
    standing = (hip > 0.8) & (withers > 0.8)               # a lying or sitting animal may hold its paws up
    still = (standing & (speed < 0.05 * np.sqrt(ref.GRAVITY * h)))[:, None] & (paw_speed < 0.1 * bl)
    out.hover = float(np.mean((lift > 0.03) & (lift < 0.15) & still) / max(np.mean(still), 1e-9)) if still.any() else 0.0
    _behaviour_measures(out, pos, fps, rest, bl, h, speed, fwd, left, hip, withers)
    src = clip.joint_positions()
    if len(src) > 3:
        out.jerk = float(np.linalg.norm(np.diff(src, n=3, axis=0), axis=-1).mean() * clip.fps ** 3 / bl)
    return out


def _longest(mask: np.ndarray, fps: float) -> float:
    """Seconds of the longest run of True."""
    m = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    edges = np.flatnonzero(np.diff(m))
    return float(np.max(edges[1::2] - edges[::2]) / fps) if edges.size else 0.0


def _behaviour_measures(out: ClipRealism, pos, fps, rest, bl, h, speed, fwd, left, hip, withers) -> None:
    """Postural and action measures for named behaviours (held-out prompt judging)."""
    out.speed = float(speed.mean()) if speed.size else 0.0
    out.froude_mean = out.speed ** 2 / (ref.GRAVITY * h)
    paw_lift = (pos[:, PAWS, 2] - np.percentile(pos[:, PAWS, 2], 5, axis=0)) / bl
    root_z = pos[:, _J["root"], 2]
    raised = root_z > np.median(root_z) + 0.05 * bl
    out.airborne = _longest(np.all(paw_lift > 0.05, axis=1) & raised, fps)
    mouth_rest = max(rest[_J["Mouth"], 2], 1e-6)
    out.mouth_low = float(np.percentile(pos[:, _J["Mouth"], 2], 5) / mouth_rest)
    hd = pos[:, _J["Mouth"]] - pos[:, _J["Neck"]]
    head_yaw = np.degrees(np.arctan2(np.einsum("ti,ti->t", hd, left), np.einsum("ti,ti->t", hd, fwd)))
    out.head_yaw = _range(head_yaw)
    out.withers_high = float(np.percentile(withers, 95))
    ground_lift = (pos[:, PAWS, 2] - np.maximum(rest[PAWS, 2], 0.0)) / bl
    fore_up = np.all(ground_lift[:, :2] > 0.1, axis=1) & np.all(ground_lift[:, 2:] < 0.05, axis=1)
    out.front_lift = _longest(fore_up, fps)
    out.hind_lift = _longest((ground_lift[:, 2] > 0.12) ^ (ground_lift[:, 3] > 0.12), fps)
    out.bow = _longest((withers < 0.75) & (hip > 0.8), fps)
    shoulders = pos[:, LEG_TOPS[0]] - pos[:, LEG_TOPS[1]]
    roll = _smooth(np.degrees(np.arctan2(shoulders[:, 2], np.maximum(np.linalg.norm(shoulders[:, :2], axis=-1),
                                                                       1e-9))), 5)
    win = max(int(fps), 2)
    best = 0.0
    for a in range(0, max(len(roll) - win, 1), max(win // 4, 1)):
        seg = roll[a:a + win]
        d = np.diff(seg)
        d = d[np.abs(d) > 0.05]                      # degrees per analysis frame: ignore numerical noise
        reversals = int(np.sum(np.sign(d[1:]) * np.sign(d[:-1]) < 0))
        if reversals >= 4:
            best = max(best, float(np.ptp(seg)))
    out.shake = best


# ---- judging against the bands --------------------------------------------------------------------------------
def gait_family(pattern: str) -> str:
    """The gait a footfall pattern belongs to (rotary/transverse gallop and half-bound → gallop)."""
    for g, pats in ref.GAIT_PATTERNS.items():
        if pattern in pats:
            return g
    return pattern


def judge(m: ClipRealism, gait: str | None = None, species: str = "") -> dict:
    """Each measure of a locomotion clip beside its band: {measure: (value, band text, inside)}.

    ``gait`` is the gait the clip is meant to show (a prompt's); None judges the gait it shows."""
    gait = gait or gait_family(m.gait)
    back = "flexible" if species in ref.FLEXIBLE_BACK else "stiff"
    out: dict[str, tuple[float, str, bool]] = {}
    if not m.strides:
        out["strides"] = (0.0, "≥ 1 stride", False)
        return out
    fr = m.stride_median("froude")
    rel = m.stride_median("relative_stride")
    fq = m.stride_median("dimensionless_frequency")
    tol = ref.CURVE_TOLERANCE
    pred_l, pred_f = float(ref.relative_stride(fr)), float(ref.dimensionless_frequency(fr))
    out["relative stride / curve"] = (rel / pred_l, f"{1 - tol:g}–{1 + tol:g}", abs(rel / pred_l - 1) <= tol)
    out["frequency / curve"] = (fq / pred_f, f"{1 - tol:g}–{1 + tol:g}", abs(fq / pred_f - 1) <= tol)
    if gait in ref.DUTY_FACTOR:
        b = ref.DUTY_FACTOR[gait]
        out["duty factor"] = (m.duty(), b.text(), b.contains(m.duty()))
    if gait in ref.FROUDE:
        b = ref.FROUDE[gait]
        out["Froude"] = (fr, b.text(), b.contains(fr))
    if gait in ref.GAIT_PATTERNS:
        ph = m.phases()
        err = min(pattern_error(ph, p) for p in ref.GAIT_PATTERNS[gait])
        out["footfall error"] = (err, f"≤ {ref.FOOTFALL_TOLERANCE:g}", bool(np.isfinite(err) and
                                                                         err <= ref.FOOTFALL_TOLERANCE))
    key = (back, "gallop" if gait in ("canter", "bound") and back == "stiff" else gait)
    if key in ref.SPINE_FLEXION:
        b = ref.SPINE_FLEXION[key]
        out["spine flexion °"] = (m.spine_flexion, b.text(), b.contains(m.spine_flexion))
    if gait == "trot":
        b = ref.TAIL_PITCH_TROT
        out["tail pitch °"] = (m.tail_pitch, b.text(), b.contains(m.tail_pitch))
    if gait in ("walk", "trot"):
        b = ref.HEAD_NOD if back == "stiff" else ref.HEAD_MOTION
        out["head vertical bl"] = (m.head_vertical, b.text(), b.contains(m.head_vertical))
    b = ref.LATERAL_ACCELERATION
    out["lateral accel g"] = (m.lateral_acceleration, b.text(), b.contains(m.lateral_acceleration))
    b = ref.UNDER_FLOOR
    out["under floor bl"] = (m.under_floor, b.text(), b.contains(m.under_floor))
    return out


def seed_spread(clips: list[ClipRealism]) -> float:
    """Coefficient of variation of the median stride frequency across clips of one prompt (seeds)."""
    f = np.array([1.0 / c.stride_median("period") for c in clips if c.strides])
    return float(np.std(f) / np.mean(f)) if f.size >= 2 else float("nan")


__all__ = ["ANALYSIS_FPS", "ClipRealism", "Stride", "analyse", "contacts", "gait_family", "judge",
           "mirror_phases", "nearest_pattern", "pattern_error", "seed_spread"]
