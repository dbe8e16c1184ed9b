"""Full ``ros2msg`` message definitions, as rosbag2 writes them into MCAP schemas.

The text of a type is its ``.msg`` file followed, for every nested type it uses
(recursively, each once), by a line of 80 ``=``, a line ``MSG: pkg/Name`` and that type's
``.msg`` text. Files are found in ``<prefix>/share/<pkg>/msg/<Name>.msg`` for every prefix
on AMENT_PREFIX_PATH, which covers both the PyPI wheels and our own colcon install.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})
SEPARATOR = '=' * 80
_ARRAY_SUFFIX = re.compile(r'\[[^\]]*\]$')
_BOUND_SUFFIX = re.compile(r'<=\d+$')


class MessageDefinitionNotFound(LookupError):
    """No ``.msg`` file for a type on any AMENT_PREFIX_PATH prefix."""


def _prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def normalize_type_name(type_name: str) -> tuple[str, str]:
    """Split ``pkg/msg/Name`` or ``pkg/Name`` into ``(pkg, Name)``.

    Args:
        type_name: ROS type name.

    Returns:
        Package and message name.
    """
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'not a message type name: {type_name!r} (expected pkg/msg/Name)')


def find_msg_file(package: str, name: str) -> Path:
    """Locate ``share/<package>/msg/<name>.msg`` on AMENT_PREFIX_PATH.

    Raises:
        MessageDefinitionNotFound: naming the prefixes that were searched.
    """
    prefixes = _prefixes()
    for prefix in prefixes:
        path = prefix / 'share' / package / 'msg' / f'{name}.msg'
        if path.is_file():
            return path
    raise MessageDefinitionNotFound(
        f'{package}/msg/{name}.msg not found under AMENT_PREFIX_PATH '
        f'({", ".join(map(str, prefixes)) or "empty"}); source scripts/env.sh')


def nested_types(text: str, package: str) -> list[tuple[str, str]]:
    """Types of the fields of a ``.msg`` text that are messages themselves, in order.

    Args:
        text: ``.msg`` file contents.
        package: package of the message, for unqualified type names.

    Returns:
        ``(pkg, Name)`` pairs, duplicates removed.
    """
    found: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        field_type = _BOUND_SUFFIX.sub('', _ARRAY_SUFFIX.sub('', field_type))
        if field_type in PRIMITIVE_TYPES or field_type.startswith(('string<=', 'wstring<=')):
            continue
        if '/' in field_type:
            ref = normalize_type_name(field_type)
        elif field_type == 'Header':
            ref = ('std_msgs', 'Header')
        else:
            ref = (package, field_type)
        if ref not in found:
            found.append(ref)
    return found


def full_definition(type_name: str) -> str:
    """The complete ``ros2msg`` text of a type with all its dependencies.

    Args:
        type_name: e.g. ``sensor_msgs/msg/JointState``.

    Returns:
        Definition text for an MCAP schema of encoding ``ros2msg``.
    """
    package, name = normalize_type_name(type_name)
    main_text = find_msg_file(package, name).read_text()
    parts = [main_text.rstrip('\n')]
    seen = {(package, name)}
    queue = nested_types(main_text, package)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dep_text = find_msg_file(*dep).read_text()
        parts.append(f'{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{dep_text.rstrip()}')
        queue.extend(d for d in nested_types(dep_text, dep[0]) if d not in seen)
    return '\n'.join(parts) + '\n'
