"""Joint-space ground truth for close pairs (paper §III-A/B, eq. 4–7).

``JointSpacePair`` (bodies, joints qR, box, rest pose) → ``CollisionOracle`` (exact coal mesh
collision, batched, process-parallel) → ``sample_faces`` (the faces of bounded boxes, where contact
at a joint limit can be a sliver) and ``sample_surface`` (bisection, eq. 4) →
``SurfaceDistance`` (dS, witness, JS: eq. 5–7) → ``sample_dataset`` / ``save_dataset`` /
``load_dataset`` (one versioned .npz).
"""

from hybrid_collision.jointspace.box import JointBox
from hybrid_collision.jointspace.dataset import (
    FORMAT_VERSION,
    JointSpaceDataset,
    label_grid,
    load_dataset,
    sample_dataset,
    save_dataset,
)
from hybrid_collision.jointspace.grid import JointSpaceGrid, grid_axes, grid_points, surface_coverage
from hybrid_collision.jointspace.oracle import CollisionOracle
from hybrid_collision.jointspace.pair import JointSpacePair
from hybrid_collision.jointspace.presets import solo12_shoulder, talos_left_shoulder
from hybrid_collision.jointspace.sampling import (
    FaceSample,
    SurfaceSample,
    bisect,
    box_faces,
    face_budget,
    sample_faces,
    sample_surface,
    surface_components,
)
from hybrid_collision.jointspace.signed_distance import SignedDistance, SurfaceDistance, surface_normals
from hybrid_collision.jointspace.symmetry import LEG_SIGNS, SymmetryCheck, symmetry_agreement

__all__ = [
    "FORMAT_VERSION",
    "LEG_SIGNS",
    "CollisionOracle",
    "FaceSample",
    "JointBox",
    "JointSpaceDataset",
    "JointSpaceGrid",
    "JointSpacePair",
    "SignedDistance",
    "SurfaceDistance",
    "SurfaceSample",
    "SymmetryCheck",
    "bisect",
    "box_faces",
    "face_budget",
    "grid_axes",
    "grid_points",
    "label_grid",
    "load_dataset",
    "sample_dataset",
    "sample_faces",
    "sample_surface",
    "save_dataset",
    "solo12_shoulder",
    "surface_components",
    "surface_coverage",
    "surface_normals",
    "symmetry_agreement",
    "talos_left_shoulder",
]
