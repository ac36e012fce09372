"""The project's exceptions: one base class so the CLI can turn any of them into one line."""

from __future__ import annotations

from pathlib import Path


class IntergenPhysError(Exception):
    """Base class of every error the project raises on bad input.

    ``source`` names the file (or item) the problem is about; ``str(err)`` is one
    readable line ``"<source>: <problem>"``.
    """

    def __init__(self, message: str, source: str | Path | None = None) -> None:
        self.message = message
        self.source = None if source is None else str(source)
        super().__init__(f"{self.source}: {message}" if self.source else message)


class ParameterError(IntergenPhysError):
    """A parameter has a value that cannot be used.

    ``parameter`` is its name in the Python API (``frames``, ``batch_size``) and ``problem``
    the rest of the sentence (``"must be >= 2, got 0"``); the command line shows the
    parameter as its flag (``--frames must be >= 2, got 0``).
    """

    def __init__(self, parameter: str, problem: str, source: str | Path | None = None) -> None:
        self.parameter, self.problem = parameter, problem
        super().__init__(f"{parameter} {problem}", source)


class ClipError(IntergenPhysError):
    """A clip (file or array) is malformed: shapes, NaN/Inf, fps, frame count, corrupt file."""


class FormatError(IntergenPhysError):
    """An input file of another format (BVH, InterHuman npy, sampler output) is malformed."""


class DatasetError(IntergenPhysError):
    """A dataset folder is missing pieces or holds malformed items."""


class SkeletonError(IntergenPhysError):
    """Unknown joint names or a skeleton that does not match SMPL-22."""


class DivergedError(IntergenPhysError):
    """A sample left the motion any person can make (:mod:`intergen_phys.sampling.output_check`)."""
