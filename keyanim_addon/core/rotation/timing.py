"""Kinegraph timings for rotation intervals: every kind of core.kinegraph, with ease durations in frames.

A ``Timing`` is the α(T) of ``rotation.segment_parameter``; unlike a plain ``T ↦ α`` function it also
knows the interval lengths, which ease durations (accelerate over n frames) need. HOLD and JUMP are
*stepped*: the orientation holds a key, then takes the next one, so they are written as CONSTANT keys
(exact, no fitting) instead of a fitted curve.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..kinegraph import graphs as kinegraph

STEPPED = ("HOLD", "JUMP")


@dataclass(frozen=True)
class Timing:
    """The kinegraph that times every key interval of a rotation (see kinegraph.alpha for the fields)."""

    kind: str = "LINEAR"
    shape: str = "QUADRATIC"
    m: float = 0.0
    n: float = 0.0
    jump_at: float = 0.5
    samples: Optional[tuple[np.ndarray, np.ndarray]] = None
    ease_in_frames: float = 0.0
    ease_out_frames: float = 0.0

    @property
    def stepped(self) -> bool:
        """True for HOLD and JUMP: piecewise-constant orientation, written as CONSTANT keys."""
        return self.kind in STEPPED

    @property
    def durations(self) -> bool:
        """True for eases given as durations in frames (α depends on the interval length)."""
        return self.kind in kinegraph.EASES and self.shape == "DURATION"

    def _phases(self) -> tuple[float, float]:
        """(ease-in, ease-out) frames this kind uses."""
        n_in = float(self.ease_in_frames) if self.kind in ("EASE_IN", "EASE_IN_OUT") else 0.0
        n_out = float(self.ease_out_frames) if self.kind in ("EASE_OUT", "EASE_IN_OUT") else 0.0
        return n_in, n_out

    def check(self, lengths: np.ndarray) -> "Timing":
        """Return self if it can time intervals of these lengths (frames), else raise ValueError with the reason."""
        lengths = np.asarray(lengths, dtype=np.float64)
        if self.durations:
            n_in, n_out = self._phases()
            kinegraph.ease_duration_profile(np.zeros(1), n_in, n_out, lengths)
        else:
            kinegraph.alpha(self.kind, np.array([0.5]), **self.options())
        return self

    def options(self) -> dict:
        """Keyword arguments of kinegraph.alpha / plan_keys (without the interval length)."""
        return dict(shape=self.shape, m=self.m, n=self.n, jump_at=self.jump_at, samples=self.samples,
                    ease_in_frames=self.ease_in_frames, ease_out_frames=self.ease_out_frames)

    def at(self, big_t: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """α at normalized times ``big_t`` of intervals ``lengths`` frames long (same shape)."""
        big_t = np.asarray(big_t, dtype=np.float64)
        if self.durations:
            n_in, n_out = self._phases()
            lengths = np.asarray(lengths, dtype=np.float64)
            return kinegraph.ease_duration_profile(np.clip(big_t, 0.0, 1.0) * lengths, n_in, n_out, lengths)
        return kinegraph.alpha(self.kind, big_t, **self.options())

    def __call__(self, big_t: np.ndarray) -> np.ndarray:
        """α of a one-frame interval (the plain ``T ↦ α`` form; durations need ``at``)."""
        return self.at(big_t, np.ones_like(np.asarray(big_t, dtype=np.float64)))

    def recipe(self) -> dict:
        """The timing as plain values for a custom property."""
        out = {"kinegraph": self.kind, "shape": self.shape, "slope_start": float(self.m), "slope_end": float(self.n),
               "jump_at": float(self.jump_at), "ease_in_frames": float(self.ease_in_frames),
               "ease_out_frames": float(self.ease_out_frames)}
        if self.samples is not None:
            out["sketch_t"] = [float(v) for v in self.samples[0]]
            out["sketch_a"] = [float(v) for v in self.samples[1]]
        return out

    @classmethod
    def from_recipe(cls, recipe) -> "Timing":
        """The timing stored by ``recipe`` (older recipes lack the newer fields)."""
        get = recipe.get
        samples = None
        if get("sketch_t", None) is not None:
            samples = (np.array(list(get("sketch_t")), dtype=np.float64),
                       np.array(list(get("sketch_a")), dtype=np.float64))
        return cls(get("kinegraph", "LINEAR"), get("shape", "QUADRATIC"), float(get("slope_start", 0.0)),
                   float(get("slope_end", 0.0)), float(get("jump_at", 0.5)), samples,
                   float(get("ease_in_frames", 0.0)), float(get("ease_out_frames", 0.0)))
