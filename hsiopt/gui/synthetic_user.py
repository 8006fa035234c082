"""A simulated person with the synthetic armband: calibrates, then performs a GUI session.

Everything goes through the real intention decoder, so what reaches the GUI is what a person
with a Myo would produce, mistakes included:

1. **Calibration.** The paper's one-minute protocol (five gestures, 3 s each, cycling) on a
   :class:`~hsiopt.myo.synthetic.SyntheticArmband`; a :class:`~hsiopt.myo.gestures.GestureHMM` is
   trained on it (``fit_calibration``).
2. **Session.** For every event of a SESSION.json the person moves the arm to the target, waits,
   makes the gesture (fist = left click, spread = right click, wave up / down = scroll +1 / -1)
   and relaxes; a ``move`` event is only the reach. The same session parameters as the
   calibration are used (the same person wearing the band), the EMG comes from the synthetic
   armband with that gesture schedule and the IMU from :func:`~hsiopt.myo.arm_motion.simulate_arm_imu`
   on the arm path, with 1 degree orientation and 1 deg/s gyro noise.
3. **Decoding.** :class:`~hsiopt.myo.pipeline.IntentionDecoder` (HMM forward recursion + Kalman arm
   decoder) turns the blocks into :class:`~hsiopt.myo.events.PointerEvent` s in figure fractions.

Timing (hsiopt's choices): each action starts at the script's time or when the previous action
is over, whichever is later; a reach takes :data:`REACH_S`, then the person settles for
:data:`SETTLE_S`, holds the gesture :data:`HOLD_S` and relaxes for :data:`RELAX_S`. The arm path
between targets is the minimum-jerk stroke of :func:`hsiopt.myo.human.minimum_jerk` (Flash & Hogan
1985), the human model's own; :func:`arm_path` is the one place here that generates motion, so the
model's feedback and noise (:func:`hsiopt.myo.human.simulate_tracking`) can replace it.

The pointer board: the figure (fractions 0..1 both ways) spans :data:`BOARD_M` = 0.6 m x 0.4 m
of fingertip travel at the neutral pointing direction (the figure's centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsiopt.errors import InputError

__all__ = [
    "BOARD_M",
    "CalibratedUser",
    "PerformedSession",
    "arm_path",
    "calibrate_user",
    "gesture_for",
    "perform_session",
    "pointer_mapping",
]

#: Fingertip metres spanned by the figure's width and height.
BOARD_M = (0.6, 0.4)
REACH_S = 0.8
SETTLE_S = 0.4
HOLD_S = 1.4
RELAX_S = 1.0
LEAD_IN_S = 1.5
ORIENTATION_NOISE_DEG = 1.0
GYRO_NOISE_DPS = 1.0


def pointer_mapping():
    """Fingertip metres -> figure fractions (:class:`hsiopt.myo.kalman.PointerMapping`)."""
    from hsiopt.myo.kalman import PointerMapping

    return PointerMapping(x_range=(0.0, 1.0), y_range=(0.0, 1.0),
                          gain=(1.0 / BOARD_M[0], 1.0 / BOARD_M[1]), origin=(0.5, 0.5))


def gesture_for(kind: str, button: str | None = None, step: int = 0) -> str | None:
    """The gesture the paper assigns to a pointer action (None for a plain move)."""
    if kind == "click":
        return {"left": "fist", "right": "spread"}[button]
    if kind == "scroll":
        return "wave_up" if step > 0 else "wave_down"
    return None


@dataclass(frozen=True)
class CalibratedUser:
    """A simulated person after the calibration minute.

    Attributes
    ----------
    model : GestureHMM
        Trained on this person's calibration.
    session : SessionParams
        How the band sits on this person's arm today (shared by calibration and use).
    calibration_accuracy : float
        Frame accuracy of the model on a *second*, held-out calibration minute of the same
        person (not the one it was trained on).
    seed : int
    """

    model: object
    session: object
    calibration_accuracy: float
    seed: int


def calibrate_user(seed: int = 0) -> CalibratedUser:
    """Record one calibration minute, train the HMM, and score it on a held-out minute."""
    from hsiopt.myo.gestures import GestureHMM
    from hsiopt.myo.samples import split_blocks
    from hsiopt.myo.synthetic import SyntheticArmband, calibration_schedule, schedule_labels

    seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, size=2)
    band = SyntheticArmband(seed=int(seeds[0]), gesture_schedule=calibration_schedule(), arm_path=False)
    emg, _ = split_blocks(band.blocks())
    model = GestureHMM().fit_calibration(emg.emg)
    held_out = SyntheticArmband(seed=int(seeds[1]), gesture_schedule=calibration_schedule(),
                                session=band.session, arm_path=False)
    emg2, _ = split_blocks(held_out.blocks())
    decoded = model.decode(emg2.emg)
    truth = schedule_labels(calibration_schedule(), decoded.t)
    accuracy = float(np.mean(decoded.states == truth))
    return CalibratedUser(model=model, session=band.session, calibration_accuracy=accuracy,
                          seed=int(seed))


@dataclass(frozen=True)
class Action:
    """One intended action: reach ``target`` (figure fractions), then make ``gesture``."""

    start: float
    reached: float
    gesture_on: float
    gesture_off: float
    end: float
    target: tuple[float, float]
    gesture: str | None
    event: object


def plan_actions(events, figure_point) -> list[Action]:
    """When the simulated person does what (see the module docstring)."""
    actions, clock = [], LEAD_IN_S
    for event in events:
        start = max(float(event.t) + LEAD_IN_S, clock)
        target = figure_point(event.panel, event.x, event.y)
        gesture = gesture_for(event.kind, event.button, event.step)
        reached = start + REACH_S
        on = reached + SETTLE_S
        off = on + (HOLD_S if gesture else 0.0)
        end = off + (RELAX_S if gesture else 0.0)
        actions.append(Action(start, reached, on, off, end, target, gesture, event))
        clock = end
    return actions


def arm_path(t, actions, start=(0.5, 0.5)) -> tuple[np.ndarray, np.ndarray]:
    """The pointing target over time: minimum-jerk reaches between the actions' targets.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    actions : list of Action
    start : (float, float)
        Where the pointer rests before the first action (figure fractions).

    Returns
    -------
    position, velocity : ndarray, shape (n, 2)
        Figure fractions and fractions per second.
    """
    from hsiopt.myo.human import minimum_jerk

    t = np.asarray(t, dtype=float)
    position = np.tile(np.asarray(start, dtype=float), (t.size, 1))
    velocity = np.zeros_like(position)
    previous = np.asarray(start, dtype=float)
    for action in actions:
        target = np.asarray(action.target, dtype=float)
        moving = (t >= action.start) & (t < action.reached)
        if moving.any():  # a zero-length reach has no samples (and no stroke)
            position[moving], velocity[moving] = minimum_jerk(
                previous, target, action.reached - action.start, t[moving] - action.start)
        position[t >= action.reached] = target
        velocity[t >= action.reached] = 0.0
        previous = target
    return position, velocity


def gesture_schedule(actions, total: float) -> list[tuple[str, float]]:
    """EMG schedule (gesture, seconds): rest except while a gesture is held."""
    schedule, clock = [], 0.0
    for action in actions:
        if action.gesture is None:
            continue
        if action.gesture_on > clock:
            schedule.append(("rest", action.gesture_on - clock))
        schedule.append((action.gesture, action.gesture_off - action.gesture_on))
        clock = action.gesture_off
    if total > clock:
        schedule.append(("rest", total - clock))
    return schedule


@dataclass(frozen=True)
class PerformedSession:
    """What the simulated person did and what the decoder made of it.

    Attributes
    ----------
    events : list of PointerEvent
        Decoded events, figure fractions, time order (moves at the IMU rate, thinned).
    frames : list of (t, gesture, posterior)
        Every decoded feature frame with the posterior of the decided gesture.
    actions : list of Action
        The intended actions (targets in figure fractions, times).
    duration : float
        Seconds of armband data.
    """

    events: list
    frames: list
    actions: list
    duration: float

    def intended(self) -> list[tuple[float, str]]:
        return [(a.gesture_on, a.gesture) for a in self.actions if a.gesture]


class _RecordingFrameDecoder:
    """HMM frame decoder that also keeps the posterior of every decision."""

    def __init__(self, model):
        from hsiopt.myo.pipeline import HmmFrameDecoder

        self.inner = HmmFrameDecoder(model)
        self.posteriors: list[float] = []

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, frame):
        from hsiopt.myo.samples import GESTURES

        gesture = self.inner(frame)
        self.posteriors.append(float(self.inner.posterior[GESTURES.index(gesture)]))
        return gesture


def perform_session(user: CalibratedUser, events, figure_point, seed: int = 0) -> PerformedSession:
    """Simulate ``user`` performing SESSION ``events`` and decode the armband (module docstring).

    Parameters
    ----------
    user : CalibratedUser
    events : list of SessionEvent
    figure_point : callable (panel, px, py) -> (fx, fy)
        Where a panel point is in the figure.
    seed : int
        EMG and IMU noise of this session.
    """
    from hsiopt.myo.arm_motion import simulate_arm_imu
    from hsiopt.myo.kalman import ArmDecoder
    from hsiopt.myo.pipeline import IntentionDecoder
    from hsiopt.myo.samples import ImuBlock
    from hsiopt.myo.synthetic import SyntheticArmband

    if not events:
        raise InputError("the session has no events for the simulated user to perform")
    actions = plan_actions(events, figure_point)
    total = actions[-1].end + 1.5
    rng = np.random.default_rng(seed)
    band = SyntheticArmband(seed=int(rng.integers(2**31 - 1)),
                            gesture_schedule=gesture_schedule(actions, total),
                            session=user.session, arm_path=False)
    mapping = pointer_mapping()
    board = np.asarray(BOARD_M)
    imu_rng = np.random.default_rng(int(rng.integers(2**31 - 1)))
    frame_decoder = _RecordingFrameDecoder(user.model)
    decoder = IntentionDecoder(
        frame_decoder, features=user.model.settings,
        arm=ArmDecoder(center=None, mapping=mapping, orientation_noise_deg=ORIENTATION_NOISE_DEG,
                       gyro_noise_dps=GYRO_NOISE_DPS),
        min_move=0.002, keep_history=True, batch_s=0.2)
    out = []
    for block in band.blocks():
        if isinstance(block, ImuBlock):
            position, velocity = arm_path(block.t, actions)
            q, a, g = simulate_arm_imu(block.t, (position - 0.5) * board, velocity_xy=velocity * board,
                                       path_kind="samples",
                                       orientation_noise_deg=ORIENTATION_NOISE_DEG,
                                       gyro_noise_dps=GYRO_NOISE_DPS, seed=imu_rng)
            block = ImuBlock(t=block.t, quaternion=q, accel=a, gyro=g)
        out.extend(decoder.feed(block))
    out.extend(decoder.finish())
    frames = [(f.t, f.gesture, p) for f, p in zip(decoder.frames, frame_decoder.posteriors)]
    return PerformedSession(events=out, frames=frames, actions=actions, duration=total)
