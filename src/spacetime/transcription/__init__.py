"""How a trajectory becomes decision variables (see docs/theory.md for the exact layouts)."""

from spacetime.transcription.base import REPRESENTATIONS, Transcription, make_transcription

__all__ = ["REPRESENTATIONS", "Transcription", "make_transcription"]
