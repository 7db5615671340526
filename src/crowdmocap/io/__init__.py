"""Input and output: capture readers (C3D, Vicon Nexus CSV), C3D writers, result files.

Importing this package is cheap: it needs numpy only (no ezc3d, no matplotlib; PedPy
is imported by :func:`to_pedpy` when called).

Reading
    :func:`read_capture` (C3D or Nexus CSV by content), :func:`read_c3d`,
    :func:`read_nexus_csv`, :func:`inspect_capture`, :func:`is_unlabeled_name`,
    :func:`labeling_from_labels`.
Writing
    :func:`write_c3d`, :func:`write_labeled_c3d`, :func:`write_trajectories_csv`,
    :func:`write_markers_csv`, :func:`write_pedpy_txt`, :func:`to_pedpy`, and the
    readers of our own outputs :func:`read_trajectories_csv`, :func:`read_markers_csv`.
"""

from crowdmocap.io.c3d_layout import TruncatedDataWarning
from crowdmocap.io.c3d_reader import NonFiniteSamplesWarning, read_c3d
from crowdmocap.io.c3d_writer import write_c3d
from crowdmocap.io.capture import (
    INSPECT_KEYS,
    inspect_capture,
    is_labeled_name,
    is_unlabeled_name,
    read_capture,
)
from crowdmocap.io.json_file import write_json
from crowdmocap.io.labeled import labeling_from_labels, write_labeled_c3d
from crowdmocap.io.nexus_csv import read_nexus_csv
from crowdmocap.io.pedpy_export import to_pedpy, write_pedpy_txt
from crowdmocap.io.tables import (
    MarkersTable,
    read_markers_csv,
    read_trajectories_csv,
    write_markers_csv,
    write_trajectories_csv,
)
from crowdmocap.io.units import UnitsWarning

__all__ = [
    "INSPECT_KEYS",
    "MarkersTable",
    "NonFiniteSamplesWarning",
    "TruncatedDataWarning",
    "UnitsWarning",
    "inspect_capture",
    "is_labeled_name",
    "is_unlabeled_name",
    "labeling_from_labels",
    "read_c3d",
    "read_capture",
    "read_markers_csv",
    "read_nexus_csv",
    "read_trajectories_csv",
    "to_pedpy",
    "write_c3d",
    "write_json",
    "write_labeled_c3d",
    "write_markers_csv",
    "write_pedpy_txt",
    "write_trajectories_csv",
]
