"""File formats: the clip (the one unit every command reads and writes) and converters."""

from intergen_phys.formats.clip import Clip, load_clip, save_clip

__all__ = ["Clip", "load_clip", "save_clip"]
