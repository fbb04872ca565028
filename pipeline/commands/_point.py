"""The swing-leg policy of one BSLIP point, shared by ``fixed-point`` and ``perturb``."""

from __future__ import annotations

import argparse

from pipeline.errors import UsageError


def point_policy(args: argparse.Namespace) -> str:
    """The policy of ``--policy``, ``--phi0`` and ``--alpha0``, refusing contradictions.

    ``--phi0`` belongs to the aperture policy and ``--alpha0`` to the attack policy:
    exactly one is given, and ``--policy`` (optional) must be the angle's own.

    Raises
    ------
    UsageError
        For both angles, neither, or an angle of the other policy.
    """
    if args.phi0 is not None and args.alpha0 is not None:
        raise UsageError(
            "give --phi0 (aperture policy) or --alpha0 (attack policy), not both: "
            "a point has one swing-leg policy"
        )
    if args.policy == "aperture" and args.alpha0 is not None:
        raise UsageError(
            "--alpha0 belongs to the attack policy; with --policy aperture give --phi0"
        )
    if args.policy == "attack" and args.phi0 is not None:
        raise UsageError(
            "--phi0 belongs to the aperture policy; with --policy attack give --alpha0"
        )
    policy = args.policy or ("attack" if args.alpha0 is not None else "aperture")
    if policy == "aperture" and args.phi0 is None:
        raise UsageError("the aperture policy needs --phi0 DEG")
    if policy == "attack" and args.alpha0 is None:
        raise UsageError("the attack policy needs --alpha0 DEG")
    return policy
