"""Pointer events and the gesture → click/scroll mapping (the paper's "gesture mapping" figure).

=============  ===========================================
gesture        event
=============  ===========================================
``fist``       ``click``, ``button="left"``
``spread``     ``click``, ``button="right"``
``wave_up``    ``scroll``, ``step=+1`` (scroll up)
``wave_down``  ``scroll``, ``step=-1`` (scroll down)
``rest``       nothing
=============  ===========================================

Onset detection with hysteresis (:class:`GestureEventMapper`), one decoded gesture per feature
frame (5 frames/s with the paper's 1 s windows and 0.2 s shift):

- a gesture fires once it has been decoded for ``onset_frames`` consecutive frames (default 2,
  i.e. 0.4 s at the paper's 5 frames/s); a shorter glitch fires nothing;
- it then stays *active*: holding it gives no further events (one held fist = one click);
- the mapper re-arms once the active gesture has been absent (rest or any other gesture) for
  ``release_frames`` consecutive frames (default 2). A different non-rest gesture that persists
  for ``max(onset_frames, release_frames)`` frames both releases and fires, so fist → spread gives
  a left then a right click without a rest in between;
- a glitch shorter than ``release_frames`` inside a held gesture neither releases nor re-fires.

Thresholds are in frames; :meth:`GestureEventMapper.from_seconds` converts seconds at a given
frame rate, which is what :class:`hsiopt.myo.pipeline.IntentionDecoder` does (0.4 s onset and
0.4 s release by default, whatever the gesture model's window shift). Why 0.4 s: on the
synthetic armband with a trained HMM (4 sessions × 2 min, 101 gestures held 1.5-4 s; 0.5 s
windows every 0.1 s, the gesture model's default) onset 0.2 s detected 99 % of the gestures with
0.26 spurious events per gesture, onset 0.4 s / release 0.4 s 100 % with 0.09, onset 0.8 s 99 %
with none, for a mean latency from the gesture's start of 0.43, 0.62 and 1.02 s.

Optionally ``scroll_repeat_frames = r`` makes a held wave repeat its scroll step every ``r``
frames (like holding a scroll wheel); by default a held wave scrolls once.

Events carry the pointer position at the time they fire, so the GUI can treat them exactly like
mouse events. :class:`PointerEvent` is a small frozen record that converts to and from plain dicts
for JSON.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from hsiopt.errors import InputError

__all__ = [
    "EVENT_KINDS",
    "BUTTONS",
    "DEFAULT_GESTURE_ACTIONS",
    "PointerEvent",
    "GestureEventMapper",
    "map_gestures_to_events",
]

EVENT_KINDS = ("move", "click", "scroll")
BUTTONS = ("left", "right")

#: gesture → (kind, button, step); ``None`` means the gesture produces no event.
DEFAULT_GESTURE_ACTIONS: dict[str, tuple[str, str | None, int] | None] = {
    "fist": ("click", "left", 0),
    "spread": ("click", "right", 0),
    "wave_up": ("scroll", None, +1),
    "wave_down": ("scroll", None, -1),
    "rest": None,
}


@dataclass(frozen=True)
class PointerEvent:
    """One pointer event, as a mouse would produce it.

    Attributes
    ----------
    t : float
        Time in seconds (the source's clock).
    kind : {"move", "click", "scroll"}
    x, y : float
        Pointer coordinates at ``t`` (the units of the :class:`~hsiopt.myo.kalman.PointerMapping`);
        NaN only when no position is known yet (no IMU sample before the event).
    button : {"left", "right"} or None
        For clicks; None otherwise.
    step : int
        For scrolls: +1 (up) or -1 (down); 0 otherwise.
    gesture : str or None
        The decoded gesture that caused a click or scroll (None for moves).
    """

    t: float
    kind: str
    x: float
    y: float
    button: str | None = None
    step: int = 0
    gesture: str | None = None

    def __post_init__(self):
        if self.kind not in EVENT_KINDS:
            raise InputError(f"event kind must be one of {', '.join(EVENT_KINDS)}, got {self.kind!r}")
        if not math.isfinite(self.t):
            raise InputError(f"event time must be finite, got {self.t!r}")
        if self.kind == "click":
            if self.button not in BUTTONS or self.step != 0:
                raise InputError(f"a click needs button 'left' or 'right' and step 0, got "
                                 f"button={self.button!r}, step={self.step!r}")
        elif self.kind == "scroll":
            if self.button is not None or self.step not in (1, -1):
                raise InputError(f"a scroll needs step +1 or -1 and no button, got "
                                 f"button={self.button!r}, step={self.step!r}")
        elif self.button is not None or self.step != 0:
            raise InputError("a move has no button and step 0")

    def to_dict(self) -> dict:
        """Plain dict for JSON (NaN coordinates stay NaN; :func:`hsiopt.io.dumps_json` writes null)."""
        return {
            "t": float(self.t),
            "kind": self.kind,
            "x": float(self.x),
            "y": float(self.y),
            "button": self.button,
            "step": int(self.step),
            "gesture": self.gesture,
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> PointerEvent:
        """Inverse of :meth:`to_dict` (``None`` coordinates become NaN)."""
        try:
            x = data.get("x")
            y = data.get("y")
            return cls(
                t=float(data["t"]),
                kind=str(data["kind"]),
                x=math.nan if x is None else float(x),
                y=math.nan if y is None else float(y),
                button=data.get("button"),
                step=int(data.get("step", 0)),
                gesture=data.get("gesture"),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"not a pointer event: {data!r} ({exc})") from None


class GestureEventMapper:
    """Turn a stream of decoded gestures (one per frame) into click and scroll events.

    Parameters
    ----------
    onset_frames : int
        Consecutive frames a gesture must be decoded before it fires (>= 1; default 2).
    release_frames : int
        Consecutive frames without the active gesture needed to re-arm after firing (>= 1; default 2).
    scroll_repeat_frames : int, optional
        If given, a held wave repeats its scroll every this many frames after firing.
    actions : mapping, optional
        gesture → (kind, button, step) or None; default :data:`DEFAULT_GESTURE_ACTIONS`.

    Examples
    --------
    >>> m = GestureEventMapper()
    >>> [e.button for g in ["rest", "fist", "fist", "fist", "rest", "rest"]
    ...  for e in m.update(0.0, g)]
    ['left']
    """

    def __init__(
        self,
        onset_frames: int = 2,
        release_frames: int = 2,
        scroll_repeat_frames: int | None = None,
        actions: Mapping[str, tuple[str, str | None, int] | None] | None = None,
    ):
        for name, value in (("onset_frames", onset_frames), ("release_frames", release_frames)):
            if int(value) != value or value < 1:
                raise InputError(f"{name} must be an integer >= 1, got {value!r}")
        if scroll_repeat_frames is not None and (
            int(scroll_repeat_frames) != scroll_repeat_frames or scroll_repeat_frames < 1
        ):
            raise InputError(f"scroll_repeat_frames must be an integer >= 1 or None, got "
                             f"{scroll_repeat_frames!r}")
        self.onset_frames = int(onset_frames)
        self.release_frames = int(release_frames)
        self.scroll_repeat_frames = None if scroll_repeat_frames is None else int(scroll_repeat_frames)
        actions = dict(DEFAULT_GESTURE_ACTIONS if actions is None else actions)
        for gesture, action in actions.items():
            if not isinstance(gesture, str):
                raise InputError(f"gesture names must be strings, got {gesture!r}")
            if action is not None:
                kind, button, step = action
                # validates the combination
                PointerEvent(0.0, kind, 0.0, 0.0, button, step)
        self.actions = actions
        self.reset()

    @classmethod
    def from_seconds(
        cls, onset_s: float = 0.4, release_s: float = 0.4, frame_rate: float = 5.0, **kwargs
    ) -> GestureEventMapper:
        """Thresholds in seconds at a given feature frame rate (rounded up to whole frames)."""
        if not (frame_rate > 0 and onset_s > 0 and release_s > 0):
            raise InputError("onset_s, release_s and frame_rate must be > 0")
        return cls(
            onset_frames=max(1, math.ceil(onset_s * frame_rate - 1e-9)),
            release_frames=max(1, math.ceil(release_s * frame_rate - 1e-9)),
            **kwargs,
        )

    def reset(self) -> None:
        """Back to the initial state (armed, nothing active)."""
        self._candidate: str | None = None
        self._count = 0
        self._active: str | None = None
        self._held_since_fire = 0
        self._away = 0

    @property
    def active(self) -> str | None:
        """The gesture that fired last and has not been released (None when armed)."""
        return self._active

    def update(self, t: float, gesture: str, x: float = math.nan, y: float = math.nan) -> list[PointerEvent]:
        """Feed the gesture decoded for the frame ending at ``t``; return the events it fires.

        Parameters
        ----------
        t : float
            Frame time in seconds.
        gesture : str
            One of the gestures in ``actions`` (by default :data:`hsiopt.myo.samples.GESTURES`).
        x, y : float
            Pointer position to stamp on the events.

        Returns
        -------
        list of PointerEvent
            Empty or one event.
        """
        if gesture not in self.actions:
            raise InputError(f"unknown gesture {gesture!r}; expected one of {', '.join(self.actions)}")
        if gesture == self._candidate:
            self._count += 1
        else:
            self._candidate, self._count = gesture, 1

        if self._active is not None:
            if gesture == self._active:
                self._away = 0
                self._held_since_fire += 1
                repeat = self.scroll_repeat_frames
                action = self.actions[gesture]
                if (repeat is not None and action is not None and action[0] == "scroll"
                        and self._held_since_fire % repeat == 0):
                    return [self._event(t, gesture, x, y)]
                return []
            self._away += 1
            if self._away >= self.release_frames:
                self._active = None
            else:
                return []
        # armed
        action = self.actions[gesture]
        if action is None or self._count < self.onset_frames:
            return []
        self._active = gesture
        self._held_since_fire = 0
        self._away = 0
        return [self._event(t, gesture, x, y)]

    def _event(self, t: float, gesture: str, x: float, y: float) -> PointerEvent:
        kind, button, step = self.actions[gesture]
        return PointerEvent(float(t), kind, float(x), float(y), button, int(step), gesture)

    def config(self) -> dict:
        return {
            "onset_frames": self.onset_frames,
            "release_frames": self.release_frames,
            "scroll_repeat_frames": self.scroll_repeat_frames,
        }


def map_gestures_to_events(
    times: Sequence[float],
    gestures: Iterable[str],
    positions: Sequence[Sequence[float]] | None = None,
    mapper: GestureEventMapper | None = None,
) -> list[PointerEvent]:
    """Run a fresh (or given) :class:`GestureEventMapper` over a whole gesture sequence.

    Parameters
    ----------
    times : sequence of float, length n
    gestures : iterable of str, length n
    positions : sequence of (x, y), length n, optional
        Pointer position at each frame.
    """
    mapper = mapper if mapper is not None else GestureEventMapper()
    gestures = list(gestures)
    times = list(times)
    if len(times) != len(gestures):
        raise InputError(f"{len(times)} times for {len(gestures)} gestures")
    if positions is not None and len(positions) != len(gestures):
        raise InputError(f"{len(positions)} positions for {len(gestures)} gestures")
    events: list[PointerEvent] = []
    for k, (t, g) in enumerate(zip(times, gestures)):
        x, y = (math.nan, math.nan) if positions is None else positions[k]
        events.extend(mapper.update(t, g, x, y))
    return events

