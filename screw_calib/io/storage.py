"""
Find and open the storage of a rosbag2 bag (MCAP or sqlite3).

A bag is a rosbag2 folder with ``metadata.yaml``, a folder holding one storage file without
metadata, or a single ``.mcap`` / ``.db3`` file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from screw_calib.core.errors import BagError


def resolve_bag_storage(bag_path: str | Path) -> Path:
    """
    Return the path rosbags opens for a bag.

    Parameters
    ----------
    bag_path : str or Path
        A rosbag2 folder with ``metadata.yaml``, a folder holding exactly one ``.mcap`` or
        ``.db3`` file without metadata, or a single storage file.

    Returns
    -------
    Path
        The folder itself, or its one storage file when it has no ``metadata.yaml``.
        Resolving an already resolved path returns it unchanged.

    Raises
    ------
    BagError
        If the path does not exist, or a folder without metadata holds no or several storage
        files.

    """
    bag_path = Path(bag_path)
    if not bag_path.exists():
        raise BagError(f'bag {bag_path}: no such file or folder')
    if bag_path.is_dir() and not (bag_path / 'metadata.yaml').exists():
        files = sorted(bag_path.glob('*.mcap')) + sorted(bag_path.glob('*.db3'))
        if len(files) == 1:
            return files[0]
        raise BagError(f'bag {bag_path}: expected a rosbag2 folder with metadata.yaml or one '
                       f'.mcap/.db3 file, got {[p.name for p in bag_path.iterdir()]}')
    return bag_path


def open_bag(bag_path: str | Path) -> Any:
    """
    Open a bag with rosbags' ``Reader`` (MCAP or sqlite3 storage).

    Parameters
    ----------
    bag_path : str or Path
        Anything ``resolve_bag_storage`` accepts.

    Returns
    -------
    rosbags.rosbag2.Reader
        The opened reader; the caller closes it (``reader.close()``).

    Raises
    ------
    BagError
        If the path does not resolve (see ``resolve_bag_storage``) or rosbags cannot open it
        (truncated, corrupt, unknown storage).

    """
    # rosbags.rosbag2 costs about 0.2 s of imports; the MCAP fast path never needs it
    from rosbags.rosbag2 import Reader

    path = resolve_bag_storage(bag_path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises ReaderError, OSError, sqlite3, yaml, struct ...
        raise BagError(f'bag {path}: cannot open it ({type(err).__name__}: {err}); '
                       'is it truncated or corrupt?') from err
    return reader
