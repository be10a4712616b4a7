"""Layer 6: animations of runs (GIF, MP4), drawn from Result objects only."""

from .render import (FORMATS, HOLD_SECONDS, MAX_FPS, MAX_FRAMES, AnimationFile, ArmPanel,
                     PendubotAnimation, animate, build_animation, check_path, check_rate,
                     frame_times)

__all__ = ["animate", "build_animation", "frame_times", "PendubotAnimation", "ArmPanel",
           "AnimationFile", "check_path", "check_rate", "FORMATS", "HOLD_SECONDS",
           "MAX_FRAMES", "MAX_FPS"]
