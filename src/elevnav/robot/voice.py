"""The clear-path voice: a tone, then a short phrase spoken by espeak-ng (Debian's
`espeak-ng`), played on the sound device when there is one, or rendered to a WAV file."""

from __future__ import annotations

import io
import shutil
import subprocess
import wave
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from elevnav.io import write_bytes_atomic

__all__ = ["Voice", "RATE"]

RATE = 22050
"""Samples per second (espeak-ng's own rate)."""


@dataclass(frozen=True)
class Voice:
    """What a beep sounds like: `tone_hz` for `tone_s` seconds, then `phrase` in `language`
    (an espeak-ng voice name, e.g. `en`, `de`, `en-us+f3`) at `volume` (0-200, espeak's
    amplitude) and `speed` (words per minute); `mute` says nothing at all."""

    phrase: str = "Excuse me, may I come in?"
    language: str = "en"
    volume: int = 100
    speed: int = 160
    tone_hz: float = 880.0
    tone_s: float = 0.3
    mute: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.volume <= 200:
            raise ValueError(f"Voice.volume = {self.volume} must be in [0, 200]")
        if not (self.tone_hz > 0 and self.tone_s >= 0 and 80 <= self.speed <= 500):
            raise ValueError("Voice.tone_hz must be > 0, tone_s >= 0 and speed in [80, 500]")

    def tone(self) -> np.ndarray:
        """The tone's int16 samples (faded in and out over 10 ms)."""
        n = int(round(self.tone_s * RATE))
        t = np.arange(n) / RATE
        fade = np.clip(np.minimum(t, self.tone_s - t) / 0.01, 0.0, 1.0)
        amp = 0.5 * min(self.volume, 100) / 100
        return (amp * 32767 * fade * np.sin(2 * np.pi * self.tone_hz * t)).astype(np.int16)

    def speech(self) -> np.ndarray:
        """The phrase's int16 samples, spoken by espeak-ng."""
        exe = shutil.which("espeak-ng")
        if exe is None:
            raise RuntimeError("the voice needs espeak-ng (apt-get install espeak-ng)")
        cmd = [
            exe,
            "-v",
            self.language,
            "-a",
            str(self.volume),
            "-s",
            str(self.speed),
            "--stdout",
            self.phrase,
        ]
        out = subprocess.run(cmd, capture_output=True, timeout=30)
        if out.returncode != 0:
            raise RuntimeError(f"espeak-ng failed: {out.stderr.decode(errors='replace').strip()}")
        with wave.open(io.BytesIO(out.stdout)) as w:
            if w.getframerate() != RATE or w.getsampwidth() != 2:
                raise RuntimeError("espeak-ng spoke at an unexpected rate or width")
            return np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16)

    def samples(self) -> np.ndarray:
        """The whole beep: the tone, 50 ms of silence, the phrase."""
        gap = np.zeros(int(0.05 * RATE), np.int16)
        return np.concatenate([self.tone(), gap, self.speech()])

    @cached_property
    def wav(self) -> bytes:
        """The beep as a mono 16-bit WAV file's bytes, made once (espeak-ng runs once)."""
        buf = io.BytesIO()
        with wave.open(buf, "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(RATE)
            w.writeframes(self.samples().tobytes())
        return buf.getvalue()

    def render(self, path: str | Path) -> Path:
        """Write the beep as a WAV file (no sound device needed), atomically."""
        write_bytes_atomic(Path(path), self.wav)
        return Path(path)

    def say(self) -> None:
        """Play the beep on the sound device, without waiting (nothing if muted, or if there
        is no player or device: the robot keeps driving)."""
        if self.mute:
            return
        player = shutil.which("aplay")
        if player is None or not Path("/dev/snd").exists():
            return
        try:
            proc = subprocess.Popen(
                [player, "-q", "-"], stdin=subprocess.PIPE, stderr=subprocess.DEVNULL
            )
            assert proc.stdin is not None
            proc.stdin.write(self.wav)
            proc.stdin.close()
        except (OSError, RuntimeError):
            return
