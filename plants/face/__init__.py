"""Quasistatic mid-face membrane plant (thesis chapter 3). See README.md in this folder."""
from motorlab.plants.face.mesh import MUSCLES, FaceMesh, build_face_mesh
from motorlab.plants.face.plant import FacePlant

__all__ = ["MUSCLES", "FaceMesh", "FacePlant", "build_face_mesh"]
