"""SemSynth: one depth frame to a tactile scene on a refreshable pin display.

The perception half follows Zatout & Larabi, "Semantic scene synthesis: application to
assistive systems"; see docs/ARCHITECTURE.md for how the modules fit together.
"""

__version__ = "0.1.0"
