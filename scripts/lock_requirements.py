#!/usr/bin/env python3
"""Rewrite requirements.txt from what .venv holds: every pip-installed distribution, exact.

The ROS wheels embed egg-info directories of their own (e.g. ``rclpy``) that are not PyPI
distributions; only ``*.dist-info`` entries are real packages and are listed.
"""

import argparse
import importlib.metadata as metadata
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402

HEADER = """\
# Exact pins of every PyPI package the project installs into .venv (a lock).
# Direct dependencies (DESIGN §1, issue #2):
#   ros-jazzy-rclpy[fastrtps] ros-jazzy-common-interfaces ros-jazzy-std-srvs   runtime
#   ros-jazzy-ament-package ros-jazzy-ament-cmake(-*) ros-jazzy-rosidl-*        interface build
#   ros-jazzy-ament-cmake-include-directories ros-jazzy-ament-cmake-ros         interface build
#   ros-jazzy-python-cmake-module ros-jazzy-fastrtps-cmake-module               interface build
#   colcon-common-extensions pin mujoco osqp numpy scipy mcap mcap-ros2-support
#   rosbags matplotlib pytest hypothesis (the fuzzing tests, issue #12)
#   pin-pink daqp quadprog proxsuite: only the controller benchmark's peer baseline (Pink
#   with each QP backend; issues #5, #13)
# Everything else is a transitive dependency of those, pinned so that a fresh machine gets
# the same set. Regenerate with: scripts/lock_requirements.py
"""


def main() -> None:
    """CLI entry point."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    project_env.ensure()
    pins = {}
    for dist in metadata.distributions():
        if str(getattr(dist, '_path', '')).endswith('.dist-info'):
            pins[dist.metadata['Name'].lower()] = dist.version
    lines = [f'{n}=={pins[n]}' for n in sorted(pins) if n not in ('pip', 'setuptools')]
    path = project_env.REPO_ROOT / 'requirements.txt'
    path.write_text(HEADER + '\n'.join(lines) + '\n')
    print(f'wrote {len(lines)} pins to {path}')


if __name__ == '__main__':
    main()
