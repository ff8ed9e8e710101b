"""Where the package's data files (config/, launch/) live, in a source tree and in a colcon install."""
from pathlib import Path

__all__ = ['PACKAGE', 'share_dir', 'config_path']

PACKAGE = 'robust_control_ros'


def share_dir():
    """Return the directory that holds ``config/`` and ``launch/``.

    In a colcon install that is ``share/robust_control_ros`` (found through the ament index);
    in a source checkout or an editable pip install it is the repository root.
    """
    source_root = Path(__file__).resolve().parents[1]
    if (source_root / 'config').is_dir():
        return source_root
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE))
    except Exception as exc:  # ament index missing or package not registered
        raise FileNotFoundError(
            f'cannot find the {PACKAGE} config directory (looked in {source_root} and the ament index)'
        ) from exc


def config_path(*parts):
    """Path of a file under ``config/``, e.g. ``config_path('barrier', 'params.yaml')``."""
    return share_dir().joinpath('config', *parts)
