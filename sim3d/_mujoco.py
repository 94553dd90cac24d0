"""MuJoCo, imported only when a 3D robot is built (``pip install -e '.[sim3d]'``)."""

from __future__ import annotations

from types import ModuleType

__all__ = ["MISSING_MUJOCO", "MujocoMissing", "require_mujoco"]

MISSING_MUJOCO = (
    "the 3D model (salto3d) needs MuJoCo: pip install -e '.[sim3d]' (or pip install mujoco)"
)
"""The one line a command prints when MuJoCo is not installed."""


class MujocoMissing(ImportError):
    """MuJoCo is not installed; ``str()`` says what to install, in one line."""


def require_mujoco() -> ModuleType:
    """The ``mujoco`` module; :class:`MujocoMissing` if it is not installed."""
    try:
        import mujoco
    except ImportError as e:
        raise MujocoMissing(MISSING_MUJOCO) from e
    return mujoco
