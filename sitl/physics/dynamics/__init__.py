"""Rigid-body dynamics of the quadrotor: the paper's printed model and a corrected variant.

``make_model("paper")`` is eqs (42)-(51) exactly as printed (the default);
``make_model("rigid-body")`` is Newton-Euler with errata E1-E3 corrected and a quaternion
attitude. Both offer the same interface (initial_state, step, derivative, outputs, pose,
from_pose), so every other part of the world works with either.
"""

from __future__ import annotations

from collections.abc import Iterable

from sitl.physics.dynamics import paper, rigid_body
from sitl.physics.dynamics.paper import STATE_NAMES, PaperModel
from sitl.physics.dynamics.rigid_body import RigidBodyModel
from sitl.physics.params import PAPER, QuadParams

VARIANTS: dict[str, type[PaperModel] | type[RigidBodyModel]] = {
    "paper": PaperModel, "rigid-body": RigidBodyModel}
TERMS = {"paper": paper.TERMS, "rigid-body": rigid_body.TERMS}

Model = PaperModel | RigidBodyModel

__all__ = ["STATE_NAMES", "TERMS", "VARIANTS", "Model", "PaperModel", "RigidBodyModel",
           "make_model"]


def make_model(
    variant: str = "paper", params: QuadParams = PAPER, without: Iterable[str] = ()
) -> Model:
    """The dynamics model of a variant, with the named terms switched off.

    Raises ValueError naming an unknown variant or term.
    """
    try:
        cls = VARIANTS[variant]
    except KeyError:
        raise ValueError(
            f"unknown dynamics {variant!r}; choose one of: {', '.join(VARIANTS)}"
        ) from None
    return cls(params, without)
