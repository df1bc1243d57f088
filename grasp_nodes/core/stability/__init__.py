"""Chapter 2 of the report: stable fingertip contacts (layer: core)."""

from .synthesizer import ContactCandidate, SynthesisConfig, SynthesisResult, synthesize

__all__ = ["ContactCandidate", "SynthesisConfig", "SynthesisResult", "synthesize"]
