"""The ``genhoi`` command line. Each subcommand lives in the module of its stage; this file
only parses arguments and dispatches."""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _fk(args: argparse.Namespace) -> int:
    from .robot import Robot

    robot = Robot.g1()
    qpos = robot.default_qpos()
    rng = np.random.default_rng(args.seed)
    limits = robot.joint_limits
    qpos[7:] = rng.uniform(limits[:, 0], limits[:, 1]) * 0.3
    poses = robot.hand_poses(qpos)
    print(f"{robot!r}")
    for side, pose in zip(("left", "right"), poses):
        print(f"{side} hand contact frame at {np.array2string(pose[:3, 3], precision=4)} m")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="genhoi", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    fk = sub.add_parser("fk", help="forward kinematics of the G1 hands at a random configuration")
    fk.add_argument("--seed", type=int, default=0)
    fk.set_defaults(handler=_fk)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .errors import GenhoiError

    try:
        return args.handler(args)
    except GenhoiError as error:
        print(f"genhoi: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
