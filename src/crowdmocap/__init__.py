"""crowdmocap: label raw crowd motion capture and reconstruct participant trajectories.

The method follows Lemercier et al., "Reconstructing Motion Capture Data for Human
Crowd Study": floor alignment and lane coordinates, ghost removal, grouping and
linking of marker fragments, marker naming (H, L, R, N), rigid-skeleton position
estimation with local polynomial least squares, and the paper's evaluations.

Importing the package is cheap and has no side effects; stages are imported from
their subpackages (``crowdmocap.io``, ``crowdmocap.labeling``, ...).
"""

__version__ = "0.1.0"
