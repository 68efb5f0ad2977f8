"""The base of every named modquad error (the cores of opt, sim and ctrl derive from it)."""


class ModquadError(ValueError):
    """Base class of every input or domain error raised by the modquad cores.

    A ``ValueError``, so the ROS nodes and the CLIs can turn any of them into ``success=false`` /
    a one-line message without catching programming errors by accident.
    """
