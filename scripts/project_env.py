#!/usr/bin/env python3
"""The project environment: one place that says which paths every process needs.

Used three ways:

* ``source scripts/env.sh`` evaluates ``python3 scripts/project_env.py --shell``;
* scripts call :func:`ensure` first: started with any python, they re-exec themselves
  under ``.venv/bin/python`` with the environment below;
* tests and the orchestration inherit that environment from their parent.

The environment puts the colcon ``install/`` prefix (merge-install) and the virtual
environment on AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH, the ROS wheels' shared libraries on
LD_LIBRARY_PATH, and the built interface packages on PYTHONPATH. It also sets the guard
variable of the ROS wheels' ``.pth`` bootstrapper so that it does not re-exec again.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
VENV_DIR = REPO_ROOT / '.venv'
INSTALL_DIR = REPO_ROOT / 'install'
PY_VERSION = 'python3.11'  # the ROS 2 Jazzy PyPI wheels are built for CPython 3.11
MARKER = 'HRP2_PROJECT_ENV'


def _site_packages(prefix: Path) -> Path:
    return prefix / 'lib' / PY_VERSION / 'site-packages'


def _prepend(paths: list[Path], current: str | None) -> str:
    parts = [str(p) for p in paths]
    if current:
        parts += [p for p in current.split(os.pathsep) if p and p not in parts]
    return os.pathsep.join(parts)


def project_environ(base: dict[str, str] | None = None) -> dict[str, str]:
    """Return a copy of ``base`` (default: ``os.environ``) with the project paths set.

    Args:
        base: environment to extend.

    Returns:
        A new environment dictionary.
    """
    env = dict(os.environ if base is None else base)
    site = _site_packages(VENV_DIR)
    ros_libs = sorted(site.glob('ros_*.libs')) if site.is_dir() else []
    env['VIRTUAL_ENV'] = str(VENV_DIR)
    env['PATH'] = _prepend([VENV_DIR / 'bin'], env.get('PATH'))
    env['AMENT_PREFIX_PATH'] = _prepend([INSTALL_DIR, VENV_DIR], env.get('AMENT_PREFIX_PATH'))
    env['CMAKE_PREFIX_PATH'] = _prepend([INSTALL_DIR, VENV_DIR], env.get('CMAKE_PREFIX_PATH'))
    env['LD_LIBRARY_PATH'] = _prepend(
        [INSTALL_DIR / 'lib', VENV_DIR / 'lib', *ros_libs], env.get('LD_LIBRARY_PATH'))
    env['PYTHONPATH'] = _prepend([_site_packages(INSTALL_DIR)], env.get('PYTHONPATH'))
    env['RMW_IMPLEMENTATION'] = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['_ROS_WHEELS_BOOTSTRAP_COMPLETE'] = '1'
    env['PYTHONUNBUFFERED'] = '1'
    env['MPLBACKEND'] = env.get('MPLBACKEND', 'Agg')
    env[MARKER] = str(REPO_ROOT)
    return env


def venv_python() -> Path:
    """Path of the project's interpreter."""
    return VENV_DIR / 'bin' / 'python3'


def ensure() -> None:
    """Re-exec the running script under the project interpreter and environment.

    Does nothing when already inside it. Exits with a clear message when the project has
    not been bootstrapped yet.
    """
    if os.environ.get(MARKER) == str(REPO_ROOT) and Path(sys.prefix) == VENV_DIR:
        return
    py = venv_python()
    if not py.exists():
        sys.exit(f'error: {py} does not exist; run `make build` in {REPO_ROOT} first')
    if not (INSTALL_DIR / 'share' / 'hrp2_interfaces').is_dir():
        sys.exit(f'error: the workspace is not built ({INSTALL_DIR} missing); run `make build`')
    os.execve(str(py), [str(py), *sys.argv], project_environ())


def shell_exports() -> str:
    """The environment as ``export NAME=value`` lines for a POSIX shell."""
    env = project_environ()
    names = ['VIRTUAL_ENV', 'PATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'LD_LIBRARY_PATH',
             'PYTHONPATH', 'RMW_IMPLEMENTATION', '_ROS_WHEELS_BOOTSTRAP_COMPLETE',
             'PYTHONUNBUFFERED', 'MPLBACKEND', MARKER]
    return '\n'.join(f'export {n}={shlex.quote(env[n])}' for n in names)


def main() -> None:
    """CLI: print the environment for a shell."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--shell', action='store_true',
                        help='print export lines for `eval` in a POSIX shell (env.sh does this)')
    args = parser.parse_args()
    if args.shell:
        print(shell_exports())
    else:
        for key, value in sorted(project_environ({}).items()):
            print(f'{key}={value}')


if __name__ == '__main__':
    main()
