"""Chapter 2 of the report: stable fingertip contacts (layer: core)."""

from .synthesizer import SynthesisConfig, SynthesisResult, synthesize

__all__ = ["SynthesisConfig", "SynthesisResult", "synthesize"]
