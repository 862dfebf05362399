"""The check every physics dataclass makes of its parameters, in a module of its own.

``params`` (torch-free) builds ``body``'s and ``friction``'s dataclasses, and they check their
parameters as ``params`` does: beside either, the two would import each other.
"""


def require_positive(**params: float) -> None:
    """Raise ``ValueError`` naming the first parameter that is not > 0."""
    for name, value in params.items():
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
