"""Whether the installed Fast DDS can enforce DDS Security.

Fast DDS is built with or without its security plugins (CMake ``SECURITY=ON``).  A build with them holds the
plugin class names of the DDS Security specification, ``DDS:Auth:PKI-DH`` (authentication),
``DDS:Access:Permissions`` (access control) and ``DDS:Crypto:AES-GCM-GMAC`` (encryption); a build without them
holds the message ``Received PID_IDENTITY_TOKEN but security is disabled`` instead.  The ``ros-fastdds`` wheel of
the PyPI ROS 2 install is built without: there, ``ROS_SECURITY_ENABLE=true`` with ``Enforce`` cannot protect
anything.  No rclpy here: the library file is read as bytes.
"""
import os
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ['SECURITY_PLUGINS', 'DISABLED_MARK', 'FastDdsSecurity', 'find_fastdds', 'fastdds_security']

#: The plugin names a Fast DDS built with security holds.
SECURITY_PLUGINS = (b'DDS:Auth:PKI-DH', b'DDS:Access:Permissions', b'DDS:Crypto:AES-GCM-GMAC')
#: The message of a Fast DDS built without security.
DISABLED_MARK = b'Received PID_IDENTITY_TOKEN but security is disabled'
_CHUNK = 1 << 20


@dataclass(frozen=True)
class FastDdsSecurity:
    """``library`` (path or None), ``available`` (all three plugins there) and ``reason`` (one line)."""

    library: Path
    available: bool
    reason: str


def _library_dirs():
    dirs = [Path(sys.prefix) / 'lib']
    for variable in ('LD_LIBRARY_PATH', 'AMENT_PREFIX_PATH'):
        for entry in filter(None, os.environ.get(variable, '').split(os.pathsep)):
            dirs.append(Path(entry) if variable == 'LD_LIBRARY_PATH' else Path(entry) / 'lib')
    dirs += [Path('/usr/lib'), Path('/usr/local/lib')]
    return dirs


def find_fastdds():
    """The first ``libfastdds.so`` on the library paths rmw_fastrtps loads from (this Python's ``lib``,
    ``LD_LIBRARY_PATH``, the ament prefixes), or None."""
    for directory in _library_dirs():
        candidate = directory / 'libfastdds.so'
        if candidate.is_file():
            return candidate.resolve()
    return None


def _contains(path, needles):
    """Which of ``needles`` occur in the file (read in overlapping chunks)."""
    found = set()
    overlap = max(len(n) for n in needles)
    tail = b''
    with open(path, 'rb') as f:
        while True:
            chunk = f.read(_CHUNK)
            if not chunk:
                return found
            block = tail + chunk
            found |= {n for n in needles if n in block}
            tail = block[-overlap:]


def fastdds_security(library=None):
    """Whether ``library`` (default: :func:`find_fastdds`) was built with the DDS Security plugins."""
    library = Path(library) if library is not None else find_fastdds()
    if library is None:
        return FastDdsSecurity(None, False, 'no libfastdds.so found on the library paths')
    try:
        found = _contains(library, (*SECURITY_PLUGINS, DISABLED_MARK))
    except OSError as exc:
        return FastDdsSecurity(library, False, f'{library} cannot be read: {exc.strerror}')
    missing = [n.decode() for n in SECURITY_PLUGINS if n not in found]
    if not missing:
        return FastDdsSecurity(library, True, f'{library} has the DDS Security plugins')
    why = ' (it says "security is disabled")' if DISABLED_MARK in found else ''
    return FastDdsSecurity(library, False, f'{library} is built without DDS Security{why}: no '
                                           f'{", ".join(missing)} plugin')
